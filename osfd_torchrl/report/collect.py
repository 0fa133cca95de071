"""Find and read runs: a run is a directory holding our resolved ``config.yaml``."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import yaml


class ReportError(ValueError):
    """Unreadable input; the message names the file."""


@dataclass
class Run:
    path: Path
    config: dict
    metrics: list[dict[str, float]]
    eval: dict | None
    info: dict | None = None  # run.json: commit and command

    @property
    def finished(self) -> bool:
        return self.eval is not None

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))

    @property
    def method(self) -> str:
        algo, model = self.config["algo"], self.config["model"]
        label = f"{algo['name']}-{model['family']}"
        if model["family"] == "osfd_fixed":
            label += f" (tau={model.get('tau')})"
        elif model["family"] == "snn":
            label += f" (T={model.get('time_steps')})"
        return label

    @property
    def env(self) -> str:
        env = self.config["env"]
        parts = [env.get("label", env.get("id", "?"))]
        if env.get("radius", None) is not None and env.get("kind") in ("maze", "pacman"):
            parts.append(f"r={env['radius']}")
        if env.get("noise"):
            parts.append(f"noise={env['noise']}")
        return " ".join(parts)

    @property
    def env_base(self) -> str:
        env = self.config["env"]
        return env.get("label", env.get("id", "?"))


def _read_metrics(path: Path) -> list[dict[str, float]]:
    if not path.exists():
        return []
    try:
        with path.open() as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or "frames" not in reader.fieldnames:
                raise ReportError(f"{path}: not a metrics file (no 'frames' column in the header)")
            rows = []
            for line, row in enumerate(reader, start=2):
                if None in row or any(v is None for v in row.values()):
                    raise ReportError(f"{path}: line {line} has {len(row) - (None in row)} fields, "
                                      f"the header has {len(reader.fieldnames)}")
                try:
                    rows.append({k: float(v) for k, v in row.items() if v != ""})
                except ValueError as err:
                    raise ReportError(f"{path}: line {line}: {err}") from None
            return rows
    except (UnicodeDecodeError, csv.Error) as err:
        raise ReportError(f"{path}: {err}") from None


def load_run(path: Path) -> Run:
    path = Path(path)
    cfg_file = path / "config.yaml"
    try:
        config = yaml.safe_load(cfg_file.read_text())
    except yaml.YAMLError as err:
        raise ReportError(f"{cfg_file}: {err}") from None
    if not isinstance(config, dict) or not {"algo", "model", "env"} <= set(config):
        raise ReportError(f"{cfg_file}: not an osfd_torchrl run config (needs algo, model and env)")
    ev = None
    eval_file = path / "eval.json"
    if eval_file.exists():
        try:
            ev = json.loads(eval_file.read_text())
        except json.JSONDecodeError as err:
            raise ReportError(f"{eval_file}: {err}") from None
        if "mean" not in ev:
            raise ReportError(f"{eval_file}: no 'mean' entry")
    info_file = path / "run.json"
    info = json.loads(info_file.read_text()) if info_file.exists() else None
    return Run(path, config, _read_metrics(path / "metrics.csv"), ev, info)


def find_runs(root: Path) -> list[Run]:
    """Every run below ``root`` (or ``root`` itself), sorted by path."""
    root = Path(root)
    if not root.exists():
        raise ReportError(f"{root}: no such directory")
    dirs = sorted({p.parent for p in root.rglob("config.yaml") if ".hydra" not in p.parts})
    if not dirs:
        raise ReportError(f"{root}: no run found (a run directory holds config.yaml)")
    return [load_run(d) for d in dirs]
