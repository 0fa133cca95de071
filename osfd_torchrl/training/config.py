"""The training config composed outside ``python -m osfd_torchrl.train`` (notebooks, tests, benchmarks):
the package's own configs (``osfd_torchrl/conf/``), plus any further config directories to search."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from hydra import compose, initialize_config_module
from omegaconf import DictConfig

CONFIG_MODULE = "osfd_torchrl.conf"
CONFIG_DIR = Path(__file__).resolve().parents[1] / "conf"


def compose_config(*overrides: str, search_path: Iterable[str | Path] = ()) -> DictConfig:
    """``config.yaml`` with ``overrides`` (``"algo=ppo"``, ``"env=maze"``, ``"seed=3"``), as the command line
    composes it; ``search_path``: further config directories (``hydra.searchpath``), e.g. a study's sweeps
    for ``+reproduce=<sweep>``. Hydra's own section is left out, as in a composed job config."""
    extra = [f"hydra.searchpath=[{','.join('file://' + str(Path(p).resolve()) for p in search_path)}]"] \
        if search_path else []
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose("config", overrides=[*extra, *overrides])
