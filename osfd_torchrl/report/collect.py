"""Find and read runs: a run is a directory holding our resolved ``config.yaml``."""

from __future__ import annotations

import functools
import json
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..spiking.lif import LIFParameters
from ..training.config import CONFIG_DIR
from ..training.metrics import read_table

# the adaptive leak's defaults (LIFParameters, = conf/model/osfd.yaml: tested): an osfd run with other
# values is labelled with them
_LEAK_DEFAULTS = {k: getattr(LIFParameters, k) for k in ("tau_min", "tau_max", "beta")}
# keys added with the adaptive-leak issue: labelled where a run's config has them and they differ from
# the default; a run written before them (editions 1-2: psi=current_bias) keeps its label
_LEAK_CHOICES = {k: getattr(LIFParameters, k) for k in ("psi", "cos_center")}
# a run made at a method's tuned config (``+tuned=<name>``) has that config's leak as its own: labelled only
# where it differs from it (the third edition's OSFD is the tuned one, not a sensitivity variant)
_TUNED_ARG = re.compile(r"(?:^|\s)\+tuned=([A-Za-z0-9_.-]+)")


@functools.cache
def _leak_reference(tuned: str | None) -> dict:
    """The leak a run's label is read against: the defaults, or the tuned config's where the run names one
    that exists (``conf/tuned/<tuned>.yaml``)."""
    ref = {**_LEAK_DEFAULTS, **_LEAK_CHOICES}
    path = CONFIG_DIR / "tuned" / f"{tuned}.yaml"
    if tuned and path.is_file():
        model = (yaml.safe_load(path.read_text()) or {}).get("model") or {}
        ref.update({k: model[k] for k in ref if k in model})
    return ref


class ReportError(ValueError):
    """Unreadable input; the message names the file."""


@dataclass
class Run:
    path: Path
    config: dict
    metrics: list[dict[str, float]]
    eval: dict | None
    info: dict | None = None  # run.json: commit and command
    curve: list[dict[str, float]] = field(default_factory=list)  # eval_curve.csv rows by frames; [] without one

    @property
    def finished(self) -> bool:
        return self.eval is not None

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))

    @property
    def training_code(self) -> str | None:
        """The digest of the training code that made the run (``run.json``; None for runs made before it was
        recorded)."""
        return (self.info or {}).get("training_code")

    @property
    def tuned(self) -> str | None:
        """The tuned config the run was made at (``+tuned=<name>`` in ``run.json``'s command), or None."""
        found = _TUNED_ARG.search(str((self.info or {}).get("command", "")))
        return found.group(1) if found else None

    @property
    def method(self) -> str:
        algo, model = self.config["algo"], self.config["model"]
        label = f"{algo['name']}-{model['family']}"
        if model["family"] == "osfd_fixed":
            label += f" (tau={model.get('tau')})"
        elif model["family"] == "osfd":  # a leak other than its config's is another method (sensitivity)
            ref = _leak_reference(self.tuned)
            changed = [f"{k}={float(model[k]):g}" for k in _LEAK_DEFAULTS
                       if model.get(k) is not None and float(model[k]) != float(ref[k])]
            changed += [f"{k}={model[k]:g}" if isinstance(model[k], float) else f"{k}={model[k]}"
                        for k in _LEAK_CHOICES if model.get(k) is not None and model[k] != ref[k]]
            if model.get("tau_per_channel"):
                changed.append("tau_per_channel")
            if changed:
                label += f" ({', '.join(changed)})"
        elif model["family"] == "snn":
            label += f" (T={model.get('time_steps')})"
        return label

    @property
    def is_sensitivity(self) -> bool:
        """An OSFD run with a leak other than the default, or than its tuned config's (``method`` names it):
        not the method as configured, so the report keeps it out of every paper table and claim and shows it
        on its own."""
        return self.config["model"]["family"] == "osfd" and self.method != f"{self.config['algo']['name']}-osfd"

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


def _read_metrics(path: Path, needs: tuple[str, ...] = ("frames",), what: str = "a metrics file"
                  ) -> list[dict[str, float]]:
    """The rows of ``metrics.csv`` (or another MetricsCSV file with the columns ``needs``); an absent
    file is no rows, a bad line a ``ReportError`` naming file and line."""
    if not path.exists():
        return []
    table = read_table(path)
    missing = [c for c in needs if c not in table.header]
    if missing:
        cols = ", ".join(repr(c) for c in missing)
        raise ReportError(f"{path}: not {what} (no {cols} column in the header)")
    if table.problems:  # the training side drops such lines on resume; here the run is set aside
        line, why = table.problems[0]
        more = f" (and {len(table.problems) - 1} more bad lines)" if len(table.problems) > 1 else ""
        raise ReportError(f"{path}: line {line}: {why}{more}")
    return [{k: float(v) for k, v in row.items() if v != ""} for _, row in table.rows]


def load_run(path: Path) -> Run:
    """One run; an unreadable file raises ``ReportError`` naming it (and the line)."""
    path = Path(path)
    cfg_file = path / "config.yaml"
    try:
        config = yaml.safe_load(cfg_file.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ReportError(f"{cfg_file}: {err}") from None
    if not isinstance(config, dict) or not {"algo", "model", "env"} <= set(config):
        raise ReportError(f"{cfg_file}: not an osfd_torchrl run config (needs algo, model and env)")
    ev = _read_json(path / "eval.json")
    if ev is not None and "mean" not in ev:
        raise ReportError(f"{path / 'eval.json'}: no 'mean' entry")
    info = _read_json(path / "run.json")
    curve = _read_metrics(path / "eval_curve.csv", ("frames", "wall_time", "mean"), "an evaluation curve")
    curve.sort(key=lambda row: row["frames"])
    return Run(path, config, _read_metrics(path / "metrics.csv"), ev, info, curve)


def _read_json(path: Path) -> dict | None:
    if not path.exists():
        return None
    try:
        out = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ReportError(f"{path}: {err}") from None
    if not isinstance(out, dict):
        raise ReportError(f"{path}: not a JSON object")
    return out


@dataclass
class Skipped:
    """A run left out of the report, and why (the file and line)."""

    path: Path
    reason: str


def scan_runs(root: Path) -> tuple[list[Run], list[Skipped]]:
    """Every readable run below ``root`` (or ``root`` itself), sorted by path, and the unreadable ones
    set aside with their reason: one bad run does not stop the report on the rest. Two runs of one
    report cell with the same seed are refused (``ReportError``): they would count as two seeds."""
    root = Path(root)
    if not root.exists():
        raise ReportError(f"{root}: no such directory")
    # a hidden directory holds no run to report: Hydra's own (.hydra), and what the study driver keeps
    # out of the way (an older copy it replaced, its temp copy)
    dirs = sorted({p.parent for p in root.rglob("config.yaml")
                   if not any(part.startswith(".") for part in p.relative_to(root).parts[:-1])})
    if not dirs:
        raise ReportError(f"{root}: no run found (a run directory holds config.yaml)")
    runs, skipped = [], []
    for d in dirs:
        try:
            runs.append(load_run(d))
        except ReportError as err:
            skipped.append(Skipped(d, str(err)))
    if not runs:
        raise ReportError(f"{root}: no readable run; " + "; ".join(s.reason for s in skipped))
    check_distinct_seeds(runs)
    check_alike(runs)
    return runs, skipped


def check_distinct_seeds(runs: list[Run]) -> None:
    """The tables aggregate a cell (env, method) over its runs as seeds: a seed may appear once."""
    seen: dict[tuple[str, str, int], Run] = {}
    for r in runs:
        key = (r.env, r.method, r.seed)
        if key in seen:
            raise ReportError(f"{seen[key].path} and {r.path} are both {r.env} / {r.method} with seed {r.seed}: "
                              "a cell would count them as two seeds; keep one, or rerun one with another seed")
        seen[key] = r


# keys a cell's runs may differ in besides the seed: where and how a run computed, not what
MAY_DIFFER = ("seed", "device", "threads", "resume", "logger.", "checkpoint.", "eval.video", "model.backend",
              "model.synapse_backend")


def _leaves(tree: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in tree.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        out.update(_leaves(v, key) if isinstance(v, dict) else {key: v})
    return out


def check_alike(runs: list[Run]) -> None:
    """The tables average a cell (env, method) over its runs as seeds of one configuration: runs of a cell
    that differ in any other key (``total_frames``, ``algo.lr``, ...) are refused, naming the key, the values
    and the runs. A key some runs lack (written before it existed) and the others agree on is no difference;
    so is a missing ``training_code`` (runs made before ``run.json`` recorded it), but two digests are not."""
    cells: dict[tuple[str, str], list[Run]] = {}
    for r in runs:
        cells.setdefault((r.env, r.method), []).append(r)
    for (env, method), group in cells.items():
        if len(group) < 2:
            continue
        codes = {r.training_code for r in group if r.training_code}
        if len(codes) > 1:  # outcomes per seed change with the code: a cell is one code's seeds
            shown = "; ".join(f"{r.training_code} in {r.path}" for r in group if r.training_code)
            raise ReportError(f"{env} / {method}: its runs were made by different training code ({shown}): a cell "
                              "pools one code version's seeds; re-run the older ones or move them to a directory of "
                              "their own")
        flat = [_leaves(r.config) for r in group]
        for key in sorted(set().union(*flat)):
            if key.startswith(MAY_DIFFER) or key in MAY_DIFFER:
                continue
            values = {repr(f[key]) for f in flat if key in f}
            if len(values) > 1:
                shown = "; ".join(f"{key}={f[key]!r} in {r.path}" for r, f in zip(group, flat) if key in f)
                raise ReportError(f"{env} / {method}: its runs differ in {key} ({shown}): a cell's runs may differ "
                                  "only in their seed; move the unlike runs to a directory of their own")


def find_runs(root: Path) -> list[Run]:
    """The readable runs of ``scan_runs``; each set-aside run is a warning naming its file and line."""
    runs, skipped = scan_runs(root)
    for s in skipped:
        warnings.warn(f"run skipped: {s.reason}", stacklevel=2)
    return runs


@dataclass
class RandomBaseline:
    """A uniform-random policy's episodes on one env (``<runs>/random/*.json``), labelled like ``Run.env``."""

    path: Path
    env: str
    returns: list[float]
    successes: list[float] | None = None


def _numbers(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, (int, float)) for v in value)


def load_random(path: Path) -> RandomBaseline:
    """One random-policy baseline; a malformed file raises ``ReportError`` naming it."""
    path = Path(path)
    data = _read_json(path)
    if not isinstance(data.get("env"), str):
        raise ReportError(f"{path}: no 'env' label (a string like Run.env's, e.g. 'maze-u_shape r=1')")
    if not _numbers(data.get("returns")):
        raise ReportError(f"{path}: 'returns' is not a non-empty list of numbers")
    succ = data.get("successes")
    if succ is not None and not _numbers(succ):
        raise ReportError(f"{path}: 'successes' is not a non-empty list of numbers")
    return RandomBaseline(path, data["env"], [float(v) for v in data["returns"]],
                          [float(v) for v in succ] if succ is not None else None)


def find_random(root: Path) -> list[RandomBaseline]:
    """The baselines under ``root/random/`` (none without that folder); a malformed one is left out with
    a warning naming it, as an unreadable run is."""
    out = []
    for f in sorted((Path(root) / "random").glob("*.json")):
        try:
            out.append(load_random(f))
        except ReportError as err:
            warnings.warn(f"random baseline skipped: {err}", stacklevel=2)
    return out
