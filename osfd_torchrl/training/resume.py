"""Resume: the run's own ``config.yaml`` is the config.

``resumed_config`` (called by ``main`` with what Hydra composed and the command-line overrides) returns
the run's saved config. An override that agrees with the run is accepted (so repeating the original
command with ``resume=true`` works); one that disagrees is refused with one line, except those in
``MAY_CHANGE``: ``total_frames`` (to extend a run), ``logger.progress`` (display only) and ``device``
(where it computes: a run trained on cuda resumes on a CPU-only machine with ``device=cpu``). Hydra's own
overrides (``hydra.*``, ``hydra/...``) are Hydra's business. ``check_same_config`` is the same rule for
callers of ``train()`` that pass a config themselves.
"""

from __future__ import annotations

import json
from pathlib import Path

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from ..errors import ConfigError
from .builders import resolve_backbone
from .legacy import check_model_complete, upgrade_run_config

MAY_CHANGE = ("total_frames", "logger.progress", "device")
_ABSENT = object()
_RULE = ("a resumed run keeps its own config.yaml (only total_frames, to extend it, logger.progress and device "
         "may change)")


def saved_config(run_dir: Path) -> DictConfig:
    path = Path(run_dir) / "config.yaml"
    if not path.exists():
        raise ConfigError(f"resume: no config.yaml in {run_dir} (not a run directory)")
    try:
        saved = OmegaConf.load(path)
    except Exception as err:  # noqa: BLE001 - yaml / omegaconf parse errors of many kinds
        raise ConfigError(f"resume: {path}: {str(err).strip().splitlines()[0]}") from None
    if not isinstance(saved, DictConfig) or not {"algo", "model", "env", "total_frames"} <= set(saved):
        raise ConfigError(f"resume: {path} is not a training config")
    upgrade_run_config(saved)
    try:
        check_model_complete(saved, path)
    except ConfigError as err:
        raise ConfigError(f"resume: {err}") from None
    return saved


def saved_choices(run_dir: Path) -> dict[str, str] | None:
    """The config-group options (``algo``, ``model``, ``env``) the run was started with (``run.json``)."""
    path = Path(run_dir) / "run.json"
    try:
        return json.loads(path.read_text()).get("choices")
    except (OSError, ValueError, AttributeError):
        return None


def _plain(node):
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _show(value) -> str:
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def resumed_config(cfg: DictConfig, run_dir: Path, overrides: list[str], choices: dict[str, str]) -> DictConfig:
    """The run's config, with ``resume`` and the overridden ``MAY_CHANGE`` keys of ``cfg``; an override
    that conflicts with the run raises ``ConfigError``."""
    saved = saved_config(run_dir)
    ran_with = saved_choices(run_dir)
    composed = cfg.copy()
    resolve_backbone(composed)
    out = saved.copy()
    for ov in OverridesParser.create().parse_overrides(list(overrides)):
        key = ov.key_or_group
        if key == "resume" or key.startswith(("hydra.", "hydra/")) or key == "hydra":
            continue
        if ov.is_delete():
            raise ConfigError(f"resume: {ov.input_line} would change the run's config; {_RULE}")
        if key in choices:  # a config group: compare the option chosen
            if ran_with is None or key not in ran_with:
                raise ConfigError(f"resume: cannot check {ov.input_line} against {run_dir} (its run.json records "
                                  f"no config-group choices): leave it out; {_RULE}")
            if choices[key] != ran_with[key]:
                raise ConfigError(f"resume: {ov.input_line} conflicts with the run in {run_dir} "
                                  f"({key}={ran_with[key]}); {_RULE}")
            continue
        new = _plain(OmegaConf.select(composed, key, default=None))
        if key in MAY_CHANGE:
            OmegaConf.update(out, key, new)
            continue
        old = _plain(OmegaConf.select(saved, key, default=_ABSENT))
        if old is _ABSENT or old != new:
            was = "not set" if old is _ABSENT else f"{key}={_show(old)}"
            raise ConfigError(f"resume: {ov.input_line} conflicts with the run in {run_dir} ({was}); {_RULE}")
    out.resume = cfg.resume
    return out


def check_same_config(cfg: DictConfig, run_dir: Path) -> DictConfig:
    """``cfg`` must be the run's saved config but for ``resume`` and ``MAY_CHANGE``; returns the saved one."""
    saved = saved_config(run_dir)
    a, b = _plain(saved), _plain(cfg)
    for key in ("resume", *MAY_CHANGE):
        for d in (a, b):
            head, _, leaf = key.rpartition(".")
            node = d
            for part in filter(None, head.split(".")):
                node = node.get(part, {}) if isinstance(node, dict) else {}
            if isinstance(node, dict):
                node.pop(leaf, None)
    diff = _first_difference(a, b)
    if diff is not None:
        key, old, new = diff
        raise ConfigError(f"resume: {key}={_show(new)} differs from the run in {run_dir} ({key}={_show(old)}); "
                          f"{_RULE}")
    return saved


def _first_difference(a, b, prefix: str = ""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            d = _first_difference(a.get(k, _ABSENT), b.get(k, _ABSENT), f"{prefix}{k}.")
            if d is not None:
                return d
        return None
    if a is _ABSENT or b is _ABSENT or a != b:
        return prefix.rstrip("."), "(not set)" if a is _ABSENT else a, "(not set)" if b is _ABSENT else b
    return None
