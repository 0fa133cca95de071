"""The reproduction study (``make reproduce``), finished in parts: the paper's tables re-run run by run.

Each sweep config under ``study/conf/reproduce/`` (found through ``hydra.searchpath``: the study's configs
are not the package's) is a product of Hydra overrides (``env: a,b``, ``seed: range(5)``);
it expands into runs, each named by its overrides (``env=u_shape,model=osfd,seed=0``, Hydra's
``override_dirname``). A run trains in a scratch directory (``--work``, default ``multirun/reproduce/``; it
checkpoints, so a killed run resumes there) and, once it has finished, its small files (``config.yaml``,
``run.json``, ``metrics.csv``, ``eval_curve.csv``, ``eval.json``; not checkpoints, buffers or membranes) are
copied under ``--runs`` (default ``study/results/reproduction/runs/<sweep>/<run>/``), which is committed.
A run whose files are there is done: the next call runs only what is missing, sweep by sweep in the order
of the paper's tables and seed by seed within a sweep (so a part cut short leaves a sweep's cells with as
many seeds as each other), then the extra seeds ``study/reproduce_more_seeds.yaml`` lists for the cells
of orderings the sweeps' own seeds left unresolved (the study's second stage, seed by seed across them), until
``--max-hours`` has passed (no run starts after it; running ones finish). Then the report is rebuilt from
everything under ``--runs`` (``python -m osfd_torchrl.report``, ``comparison.md``) and ``progress.md``
lists every cell's finished seeds against the plan.

Every committed run re-runs alone, from the repository's root, with the ``command`` in its ``run.json``
(runs committed before the study had its own folder record it without ``hydra.searchpath=[file://study/conf]``:
add it; ``is_done`` takes either form).

Usage:
    python study/reproduce.py --max-hours 2                # the next ~2 h part of the study
    python study/reproduce.py --only maze_dqn --jobs 2     # one sweep
    python study/reproduce.py --report-only                # rebuild the report from committed runs
    python study/reproduce.py --launcher submitit_slurm hydra.launcher.partition=cpu --jobs 64
    python study/reproduce.py --edition 3 --max-hours 2    # the third edition (study/third_edition/plan.yaml)
The third edition runs the plan's sweeps and seeds into ``study/results/third_edition/``, each method at its
tuned config (refused until ``osfd_torchrl/conf/tuned/`` has them), and takes a committed run as done only if
it was made by the training code that runs now (``run.json``'s ``training_code``): the edition is one code
version, and a run of another is re-run (its older copy kept aside, hidden). It runs the plan's sweeps less
those ``study/third_edition/cuts.yaml`` cuts for cost (the plan's ``cut_order``, whole sweeps, before their
runs), and progress.md and comparison.md state each cut with the cells it removed.
Extra ``key=value`` arguments are passed to every run (Hydra overrides) and become part of its command: a
committed run made with other overrides is not taken as done (name another ``--runs`` for such a study).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import functools
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
# Most of the paper's orderings per hour of the machine first: table 3(a) and 1 on the mazes, 3(b) (cheap
# OSFD runs, 9 orderings), Pac-Man's 3(a)/1 and 3(b), capsuleClassic's noise rows, PPO (table 2), the radius
# claim, the MiniWorld rows (~30 min a run), fig. 8(b) last. A sweep's cells are finished before the next
# sweep starts, so each part of the study resolves claims. maze_tau_max is a labelled sensitivity sweep (the
# leak range the paper leaves open; 20 cheap OSFD runs), not a claim: the report keeps it apart.
SWEEPS = ("maze_dqn", "maze_tau", "maze_tau_max", "pacman_dqn", "pacman_tau", "pacman_noise", "ppo",
          "maze_radius", "pacman_radius", "dmlab_ppo", "pacman_noise_contest")
KEEP = ("config.yaml", "run.json", "metrics.csv", "eval_curve.csv", "eval.json")  # what is committed of a run
TRAIN = "python -m osfd_torchrl.train"
STUDY_CONF = ROOT / "study" / "conf"
# The sweeps' configs, for a run started at ROOT (a relative path: the recorded command re-runs on any checkout)
SEARCH_PATH = "hydra.searchpath=[file://study/conf]"
# The cells taken past their sweep's own seeds (the study's second stage), and to how many.
MORE_SEEDS = ROOT / "study" / "reproduce_more_seeds.yaml"
# The third edition's plan (committed before its runs): its sweeps, in run order, and its seeds.
PLAN = ROOT / "study" / "third_edition" / "plan.yaml"
# Its sweeps cut for cost (the plan's cut_order, whole sweeps, before any of their runs), each with its reason.
CUTS = ROOT / "study" / "third_edition" / "cuts.yaml"
TUNED = ROOT / "osfd_torchrl" / "conf" / "tuned"


@dataclass(frozen=True)
class Cut:
    """A sweep of the plan cut for cost: when it was decided, and why (the estimate it rests on)."""
    sweep: str
    decided: str
    why: str


@dataclass(frozen=True)
class Edition:
    sweeps: tuple[str, ...]  # those it runs (the plan's, less its cuts)
    runs: Path
    out: Path
    more_seeds: Path | None  # the second stage's extra seeds (the second edition only)
    one_code: bool  # every run made by one training code (the third edition: run.json's training_code)
    cuts: tuple[Cut, ...] = ()


def edition(number: int) -> Edition:
    """The second edition (finished: 645 runs) or the third (``PLAN``, less the sweeps ``CUTS`` cuts)."""
    if number == 2:
        return Edition(SWEEPS, ROOT / "study" / "results" / "reproduction" / "runs",
                       ROOT / "study" / "results" / "reproduction", MORE_SEEDS, one_code=False)
    if number == 3:
        runs = ROOT / "study" / "results" / "third_edition" / "runs"
        planned = yaml.safe_load(PLAN.read_text())
        cuts = load_cuts(planned, CUTS, runs)
        cut = {c.sweep for c in cuts}
        sweeps = tuple(s for s in planned["sweeps"] if s not in cut)
        return Edition(sweeps, runs, ROOT / "study" / "results" / "third_edition", None, one_code=True, cuts=cuts)
    raise SystemExit(f"error: --edition {number}: 2 or 3")


def load_cuts(planned: dict, path: Path, runs_dir: Path) -> tuple[Cut, ...]:
    """The sweeps ``path`` cuts from the plan (no file: none), refused unless they are the first of the plan's
    ``cut_order``, in its order (whole sweeps in the stated order: never a choice by results), each with the
    day it was decided and why, and none with a finished run under ``runs_dir`` (a cut comes before a sweep's
    runs, never after a look at them)."""
    if not path.exists():
        return ()
    where = _shown(path)
    entries = yaml.safe_load(path.read_text()) or []
    if not isinstance(entries, list):
        raise SystemExit(f"error: {where}: a list of cuts (sweep, decided, why), got {type(entries).__name__}")
    cuts = []
    for i, entry in enumerate(entries):
        if isinstance(entry, dict) and isinstance(entry.get("decided"), datetime.date):  # YAML reads 2026-12-25 so
            entry = {**entry, "decided": entry["decided"].isoformat()}
        if not isinstance(entry, dict) or set(entry) != {"sweep", "decided", "why"} or not all(
                isinstance(v, str) and v.strip() for v in entry.values()):
            raise SystemExit(f"error: {where}: cut {i + 1} must have exactly sweep, decided and why, each a "
                             f"non-empty string, got {entry!r}")
        cuts.append(Cut(entry["sweep"], entry["decided"], " ".join(entry["why"].split())))
    order = list(planned["cut_order"])
    if [c.sweep for c in cuts] != order[:len(cuts)]:
        raise SystemExit(f"error: {where} cuts {[c.sweep for c in cuts]}: the plan cuts whole sweeps in its "
                         f"cut_order {order}, so the cuts must be its first {len(cuts)} in that order")
    for cut in cuts:
        done = sorted(p.parent.name for p in (runs_dir / cut.sweep).glob("*/eval.json"))
        if done:
            raise SystemExit(f"error: {where} cuts {cut.sweep}, which has {len(done)} finished runs under "
                             f"{_shown(runs_dir / cut.sweep)} (e.g. {done[0]}): a sweep is cut before its runs")
    return tuple(cuts)


def cuts_markdown(cuts: tuple[Cut, ...]) -> list[str]:
    """A section (no blank line before or after it) stating each cut sweep with the cells and runs it
    removed, when and why; no cuts: no lines."""
    if not cuts:
        return []
    lines = ["## Cut from the plan", "",
             "Whole sweeps removed for cost in the plan's stated cut order (`study/third_edition/plan.yaml`, "
             "`cut_order`), before any of their runs; the orderings they test are not judged in this edition.", ""]
    for cut in cuts:
        runs = plan([cut.sweep], more_seeds=None)
        cells = sorted({r.cell for r in runs})
        lines += [f"- **{cut.sweep}** (decided {cut.decided}): {len(runs)} runs, {len(cells)} cells of "
                  f"{len(runs) // len(cells)} seeds: {'; '.join(f'`{c}`' for c in cells)}. Why: {cut.why}"]
    return lines


def check_tuned(runs: list[PlannedRun], tuned: Path = TUNED) -> None:
    """Every ``+tuned=<method>`` a planned run names has its config (the tuning's winner); else one line."""
    missing = sorted({o.split("=", 1)[1] for r in runs for o in r.overrides if o.startswith("+tuned=")
                      and not (tuned / f"{o.split('=', 1)[1]}.yaml").exists()})
    if missing:
        raise SystemExit(f"error: no tuned config for {', '.join(missing)} in {_shown(tuned)}: the third edition "
                         "runs every method at its tuned config (python study/tune.py writes them once the tuning "
                         "is done)")


@dataclass(frozen=True)
class PlannedRun:
    sweep: str
    overrides: tuple[str, ...]  # the cell's and the seed's, in the sweep's order
    extra: tuple[str, ...] = ()  # passed to every run (the command line's key=value arguments)

    @property
    def name(self) -> str:
        """Hydra's ``override_dirname``: the overrides sorted by key, ``,``-joined."""
        return ",".join(sorted(self.overrides))

    @property
    def cell(self) -> str:
        """The run's name without its seed: the cell it is one seed of."""
        return ",".join(sorted(o for o in self.overrides if not o.startswith("seed=")))

    @property
    def seed(self) -> int:
        return int(next(o for o in self.overrides if o.startswith("seed=")).split("=", 1)[1])

    @property
    def command(self) -> str:
        """What ``run.json`` records: the command that re-runs this run alone."""
        return " ".join([TRAIN, SEARCH_PATH, f"+reproduce={self.sweep}", *self.overrides, *self.extra])

    @property
    def legacy_command(self) -> str:
        """The command a run committed before the study's own folder recorded (no search path)."""
        return " ".join([TRAIN, f"+reproduce={self.sweep}", *self.overrides, *self.extra])


def sweep_params(name: str) -> dict[str, str]:
    """The ``hydra.sweeper.params`` of one sweep config."""
    path = STUDY_CONF / "reproduce" / f"{name}.yaml"
    if not path.exists():
        valid = ", ".join(SWEEPS)
        raise SystemExit(f"error: no sweep config {path.relative_to(ROOT)} (valid sweeps: {valid})")
    return {k: str(v) for k, v in yaml.safe_load(path.read_text())["hydra"]["sweeper"]["params"].items()}


def expand(params: dict[str, str]) -> list[tuple[str, ...]]:
    """The runs of a basic-sweeper product, as Hydra's own parser and sweeper expand them."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    return [tuple(run) for run in BasicSweeper.split_arguments(parsed, None)[0]]


def plan(names: list[str], seeds: int | None = None, extra: tuple[str, ...] = (),
         more_seeds: Path | None = MORE_SEEDS) -> list[PlannedRun]:
    """Every run of the named sweeps, one sweep after the other, each seed-major: all its cells' seed 0,
    then seed 1, ... (a part cut short leaves the sweep's cells with as many seeds as each other); then,
    with the sweeps' own seeds (``seeds`` None), the extra seeds ``more_seeds`` lists for some of their
    cells, seed-major across all of those cells."""
    runs, more = [], []
    for name in names:
        params = sweep_params(name)
        if "seed" not in params:
            raise SystemExit(f"error: study/conf/reproduce/{name}.yaml sweeps no seed (a cell needs seeds)")
        if seeds is not None:
            params["seed"] = f"range({seeds})"
        own = sorted((PlannedRun(name, o, extra) for o in expand(params)), key=lambda r: r.seed)  # stable
        runs += own
        if seeds is None and more_seeds is not None:
            more += _more_seeds(name, params, own, extra, more_seeds)
    return runs + sorted(more, key=lambda r: r.seed)


@functools.cache
def _more_seeds_file(path: Path) -> tuple[int, dict[str, tuple[str, ...]]]:
    """``(seeds, {sweep: cells})`` of a more-seeds file, checked for its shape."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SystemExit(f"error: {_shown(path)}: cannot read it as YAML ({e})") from None
    if not isinstance(data, dict) or set(data) != {"seeds", "cells"}:
        raise SystemExit(f"error: {_shown(path)}: expected the keys seeds and cells, got "
                         f"{sorted(data) if isinstance(data, dict) else type(data).__name__}")
    seeds, cells = data["seeds"], data["cells"]
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        raise SystemExit(f"error: {_shown(path)}: seeds must be a whole number >= 1, got {seeds!r}")
    if not isinstance(cells, dict) or not all(isinstance(v, list) and all(isinstance(c, str) for c in v)
                                              for v in cells.values()):
        raise SystemExit(f"error: {_shown(path)}: cells must map a sweep to a list of cell names")
    unknown = sorted(set(cells) - set(SWEEPS))
    if unknown:
        raise SystemExit(f"error: {_shown(path)}: unknown sweeps {', '.join(unknown)} (valid sweeps: "
                         f"{', '.join(SWEEPS)})")
    return seeds, {k: tuple(v) for k, v in cells.items()}


def _more_seeds(name: str, params: dict[str, str], own: list[PlannedRun], extra: tuple[str, ...],
                path: Path) -> list[PlannedRun]:
    """The runs that take the cells ``path`` lists for sweep ``name`` from their own seeds to its ``seeds``
    (named and ordered as the sweep's own runs: the seeds a sweep of ``range(seeds)`` would add)."""
    target, cells = _more_seeds_file(path)
    wanted = cells.get(name, ())
    have = {r.cell for r in own}
    for cell in wanted:
        if cell not in have:
            raise SystemExit(f"error: {_shown(path)}: {name} has no cell {cell!r} (its cells: "
                             f"{', '.join(sorted(have))})")
    have_seeds = {r.seed for r in own}
    new = [s for s in range(target) if s not in have_seeds]
    if not wanted or not new:
        return []
    params = {**params, "seed": ",".join(map(str, new))}
    return [r for r in (PlannedRun(name, o, extra) for o in expand(params)) if r.cell in wanted]


def select(runs: list[PlannedRun], where: str) -> list[PlannedRun]:
    """The runs whose overrides include every ``key=value`` of ``where`` (comma-separated; empty: all)."""
    wanted = [w.strip() for w in where.split(",") if w.strip()]
    for w in wanted:
        if "=" not in w:
            raise SystemExit(f"error: --where {where!r}: {w!r} is not key=value")
    chosen = [r for r in runs if all(w in r.overrides for w in wanted)]
    if wanted and not chosen:
        keys = sorted({o for r in runs for o in r.overrides if not o.startswith("seed=")})
        raise SystemExit(f"error: --where {where!r} matches no planned run (their overrides: {', '.join(keys)})")
    return chosen


def sweep_settings(name: str) -> dict[str, object]:
    """The values a sweep file sets (``total_frames``, ``eval.interval``, ``algo.eps_decay_frames``, ...),
    its defaults chain (``_dqn``, ``_budget``) first, Hydra's own keys left out."""
    path = STUDY_CONF / "reproduce" / f"{name}.yaml"
    data = yaml.safe_load(path.read_text()) or {}
    out: dict[str, object] = {}
    for entry in data.get("defaults", []):
        if isinstance(entry, str) and entry != "_self_":
            out.update(sweep_settings(entry.removeprefix("/reproduce/") if entry.startswith("/")
                                      else str(Path(name).parent / entry)))
    out.update(_leaves({k: v for k, v in data.items() if k not in ("defaults", "hydra")}))
    return out


def _leaves(tree, prefix: str = "") -> dict[str, object]:
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, object] = {}
    for k, v in tree.items():
        out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def config_drift(committed: dict, settings: dict[str, object]) -> list[str]:
    """Where a committed run's config.yaml departs from what its sweep file sets now."""
    have = _leaves(committed)
    return [f"{k}: committed {have.get(k)!r}, the sweep file {v!r}" for k, v in settings.items() if have.get(k) != v]


def is_done(run: PlannedRun, runs_dir: Path, quiet: bool = False, code: str | None = None) -> bool:
    """Its committed files are there, made by this run's command, with the values its sweep file sets now
    (a sweep file changed since, e.g. its budget, makes the run not done: named, not silently kept; the
    project's code is the commit in run.json); ``code``: also made by this training code (run.json's
    ``training_code``: an edition of one code version re-runs what another made); ``quiet``: a stale run is
    not named again."""
    path = runs_dir / run.sweep / run.name
    if not all((path / f).exists() for f in ("config.yaml", "run.json", "eval.json")):
        return False
    try:
        info = json.loads((path / "run.json").read_text())
        recorded, made_by = info.get("command"), info.get("training_code")
        committed = yaml.safe_load((path / "config.yaml").read_text())
    except (json.JSONDecodeError, yaml.YAMLError, UnicodeDecodeError, AttributeError):
        recorded, made_by, committed = None, None, None
    why = None
    if recorded not in (run.command, run.legacy_command):
        why = f"made by `{recorded}`, not `{run.command}`"
    elif code is not None and made_by != code:
        why = f"made by training code {made_by}, this edition runs at {code}"
    elif not isinstance(committed, dict):
        why = "its config.yaml is not a config"
    else:
        drift = config_drift(committed, sweep_settings(run.sweep))
        if drift:
            why = "its config differs from its sweep file's now: " + "; ".join(drift[:3]) + \
                  (f" (and {len(drift) - 3} more)" if len(drift) > 3 else "")
    if why and not quiet:
        print(f"[reproduce] {path}: {why}: not taken as done (move it away, or name another --runs)", flush=True)
    return why is None


def publish(work: Path, target: Path) -> None:
    """Copy a finished run's small files to ``target`` whole: into a temp dir, then one rename. The temp dir
    and an older copy set aside are hidden (a leading dot): the report reads no hidden directory."""
    tmp = target.with_name(f".{target.name}.incoming")
    if tmp.exists():
        shutil.rmtree(tmp)  # our own half-copied temp from a killed call
    tmp.mkdir(parents=True)
    for f in KEEP:
        if (work / f).exists():
            shutil.copy2(work / f, tmp / f)
    if target.exists():  # an older copy made by another command (is_done said so): kept beside, not lost
        target.rename(target.with_name(f".{target.name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}"))
    tmp.rename(target)


def _quoted(path: Path) -> str:
    """A path as a Hydra override value: quoted, since run names hold ``=`` and ``,``."""
    text = str(path)
    if "'" in text or "\\" in text:
        raise SystemExit(f"error: {text}: a work or runs path may not contain ' or \\ (Hydra override quoting)")
    return f"'{text}'"


def made_by(work: Path) -> str | None:
    """The training code ``work``'s run records (``run.json``'s ``training_code``), None if it records none."""
    try:
        return json.loads((work / "run.json").read_text()).get("training_code")
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError):
        return None


def train_command(run: PlannedRun, work: Path, launcher: str | None, code: str | None = None) -> list[str]:
    """A fresh run in ``work``, or its resume from the checkpoint a killed earlier call left there;
    with a Hydra ``launcher`` (Slurm), either one is a one-job multirun whose job directory is ``work``.
    ``code``: an edition of one training code resumes only a run made by it; one made by another (even a
    finished one: its resume would only evaluate the old network again) is set aside and started over."""
    base = [sys.executable, "-m", "osfd_torchrl.train"]
    recorded = made_by(work) if code is not None and (work / "run.json").exists() else code
    if (work / "checkpoint.pt").exists() and recorded == code:
        body = [f"resume={_quoted(work)}"]  # the run's own config.yaml; it names the directory itself
    else:
        if work.exists():  # killed before its first checkpoint, or another code's: set aside (never deleted)
            aside = work.with_name(f"{work.name}.{'killed' if recorded == code else 'other-code'}-"
                                   f"{time.strftime('%Y%m%d-%H%M%S')}")
            if recorded != code:
                print(f"[reproduce] {work}: made by training code {recorded}, not {code}: set aside as "
                      f"{aside.name}, started over", flush=True)
            work.rename(aside)
        body = [SEARCH_PATH, f"+reproduce={run.sweep}", *run.overrides, *run.extra]
        if launcher is None:
            body.append(f"hydra.run.dir={_quoted(work)}")
    if launcher is None:
        return base + body
    return base + ["-m", f"hydra/launcher={launcher}", f"hydra.sweep.dir={_quoted(work.parent)}",
                   f"hydra.sweep.subdir={_quoted(Path(work.name))}", *body]


def run_all(todo: list[PlannedRun], args: argparse.Namespace, runs_dir: Path,
            code: str | None = None) -> list[PlannedRun]:
    """Run ``todo``, ``args.jobs`` at a time, until done or ``args.max_hours`` has passed, publishing each
    finished run under ``runs_dir``; returns what was not started. A failed run is named and left in its
    work dir; the others go on. ``code``: the edition's training code (``train_command``)."""
    work_root = Path(args.work)
    deadline = time.time() + args.max_hours * 3600 if args.max_hours else None
    queue, active, failed = list(todo), [], []
    start = time.time()
    while queue or active:
        while queue and len(active) < args.jobs and (deadline is None or time.time() < deadline):
            run = queue.pop(0)
            work = work_root / run.sweep / run.name
            cmd = train_command(run, work, None if args.launcher == "local" else args.launcher, code)
            work.parent.mkdir(parents=True, exist_ok=True)
            log = open(work.parent / f"{run.name}.log", "a")
            print(f"[reproduce] start {run.sweep}/{run.name}", flush=True)
            active.append((run, work, subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT), log))
        if deadline is not None and time.time() >= deadline and not active:
            break
        time.sleep(0.5)
        for item in list(active):
            run, work, proc, log = item
            if proc.poll() is None:
                continue
            active.remove(item)
            log.close()
            finished = proc.returncode == 0 and (work / "eval.json").exists()
            recorded = made_by(work) if finished and code is not None else code
            if recorded != code:
                failed.append(run)  # never published as this edition's: is_done would refuse it anyway
                print(f"[reproduce] FAILED {run.sweep}/{run.name}: made by training code {recorded}, "
                      f"this edition runs at {code}", flush=True)
            elif finished:
                publish(work, runs_dir / run.sweep / run.name)
                print(f"[reproduce] done {run.sweep}/{run.name} ({(time.time() - start) / 60:.1f} min in)", flush=True)
            else:
                failed.append(run)
                print(f"[reproduce] FAILED {run.sweep}/{run.name} (exit {proc.returncode}; "
                      f"log: {work.parent / (run.name + '.log')})", flush=True)
    if failed:
        print(f"[reproduce] {len(failed)} runs failed: " + ", ".join(f"{r.sweep}/{r.name}" for r in failed), flush=True)
    return queue


RANDOM_EPISODES = 100


def random_baselines(runs_dir: Path, episodes: int = RANDOM_EPISODES) -> list[Path]:
    """``<runs_dir>/random/<env>.json``: a uniform random policy on each env cell that has committed runs,
    ``episodes`` episodes of ``training/evaluate.py`` on the env of the cell's first run as its final
    evaluation plays it (same config, seed 0's evaluation seed, same cap), the report's "above random"
    reference. Cells that have one are left as they are; returns the files written."""
    import torch
    from torchrl.envs.utils import RandomPolicy

    from osfd_torchrl.report.collect import ReportError, load_run
    from osfd_torchrl.training.evaluate import EVAL_SEED_OFFSET, evaluate
    from osfd_torchrl.training.load import load_env

    first: dict[str, tuple[Path, int | None]] = {}
    for cfg in sorted(runs_dir.glob("*/*/config.yaml")):
        if cfg.parent.parent.name == "random" or not (cfg.parent / "eval.json").exists():
            continue
        try:
            run = load_run(cfg.parent)
            first.setdefault(run.env, (cfg.parent, run.config.get("eval", {}).get("max_steps")))
        except ReportError:
            continue  # the report names it
    written = []
    for label, (run_dir, cap) in first.items():
        path = runs_dir / "random" / (label.replace(" ", "_").replace("=", "") + ".json")
        if path.exists():
            continue
        torch.manual_seed(0)  # the random actions come from torch's generator (action_spec.rand)
        env = load_env(run_dir, seed=EVAL_SEED_OFFSET)
        result = evaluate(env, RandomPolicy(env.action_spec), episodes, cap)
        env.close()
        returns, successes = result["returns"], result.get("successes", [])
        out = {"env": label, "policy": "uniform random actions", "episodes": episodes, "max_steps": cap,
               "returns": returns, "seed": EVAL_SEED_OFFSET, "config_from": _shown(run_dir),
               "command": "python study/reproduce.py"}
        if successes:
            out["successes"] = successes
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".incoming")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.rename(path)
        written.append(path)
        print(f"[reproduce] random baseline {label}: mean {sum(returns) / len(returns):.3f} over {episodes} "
              f"episodes -> {_shown(path)}", flush=True)
    return written


def progress_markdown(planned: list[PlannedRun], runs_dir: Path, jobs: int = 2, code: str | None = None,
                      cuts: tuple[Cut, ...] = ()) -> str:
    """Per sweep and cell: seeds finished of seeds planned (cells short of their plan are marked) and
    the finished runs' mean training seconds; then what is left per sweep, in hours of the machine at
    ``jobs`` runs at a time, estimated from finished runs of the same algorithm, model and env kind; then
    the sweeps cut from the plan (``cuts_markdown``; ``planned`` is without them) and the older copies set
    aside (``set_aside_markdown``). ``code``: as ``is_done``'s."""
    walls = {run: _wall_time(runs_dir / run.sweep / run.name) if is_done(run, runs_dir, quiet=True, code=code)
             else None for run in planned}
    keys = {run: _cost_key(run) for run in planned}
    cells: dict[tuple[str, str], list[float | None]] = {}
    costs: dict[tuple[str, str, str], list[float]] = {}
    for run, wall in walls.items():
        cells.setdefault((run.sweep, run.cell), []).append(wall)
        if wall is not None:
            costs.setdefault(keys[run], []).append(wall)
    done = [w for w in walls.values() if w is not None]
    lines = ["# Reproduction study: progress", "",
             f"{len(done)} of {len(planned)} planned runs finished and committed under `{_shown(runs_dir)}` "
             f"({sum(done) / 3600:.1f} h of training, two runs sharing the 2 cores); a cell marked *incomplete* "
             "has fewer seeds than planned (its tables use the seeds it has).", "",
             "| sweep | cell | seeds finished | training s per run | status |", "|---|---|---|---|---|"]
    for (sweep, cell), cell_walls in cells.items():
        got = [w for w in cell_walls if w is not None]
        status = "complete" if len(got) == len(cell_walls) else "*incomplete*" if got else "*not run*"
        mean = f"{sum(got) / len(got):.0f}" if got else "-"
        lines.append(f"| {sweep} | {cell} | {len(got)}/{len(cell_walls)} | {mean} | {status} |")
    lines += ["", "## What is left, per sweep (in the order the study runs them)", "",
              f"Hours of the machine at {jobs} runs at a time: each run left costed at the mean training "
              "seconds of the finished runs of its algorithm, model and env kind (evaluations and start-up "
              "not counted); a run with no such finished run yet has no estimate.", "",
              "| sweep | runs | finished | left | estimated hours left | runs left without an estimate |",
              "|---|---|---|---|---|---|"]
    rows = {}
    for run, wall in walls.items():
        row = rows.setdefault(run.sweep, [0, 0, 0.0, 0])  # runs, finished, estimated seconds, unknown
        row[0] += 1
        if wall is not None:
            row[1] += 1
        elif keys[run] in costs:
            row[2] += sum(costs[keys[run]]) / len(costs[keys[run]])
        else:
            row[3] += 1
    for sweep, (n, fin, secs, unknown) in rows.items():
        lines.append(f"| {sweep} | {n} | {fin} | {n - fin} | {secs / jobs / 3600:.1f} | {unknown} |")
    n, fin, secs, unknown = (sum(r[i] for r in rows.values()) for i in range(4))
    lines.append(f"| all | {n} | {fin} | {n - fin} | {secs / jobs / 3600:.1f} | {unknown} |")
    cut = cuts_markdown(cuts)
    return "\n".join(lines + ([""] + cut if cut else []) + set_aside_markdown(runs_dir)) + "\n"


def plan_status(planned: list[PlannedRun], runs_dir: Path, code: str | None = None) -> str:
    """The comparison's line on how much of the plan is in: "" once every planned run is; otherwise the count,
    and that its verdicts are interim (cells short of their seeds are judged on the seeds they have)."""
    done = sum(is_done(run, runs_dir, quiet=True, code=code) for run in planned)
    if done == len(planned):
        return ""
    return (f"**Interim: {done} of {len(planned)} planned runs are in** (progress.md lists each cell's seeds). "
            "Every verdict below is judged on the seeds its cells have so far, not the plan's; they are not "
            "this edition's verdicts until every planned run is in, and no cell gets more seeds than planned.")


def set_aside_markdown(runs_dir: Path) -> list[str]:
    """Lines naming, per sweep and training code, the older copies ``publish`` set aside beside the runs
    that replaced them (hidden ``.<run>.replaced-<time>`` directories: kept, read by no table); none: no lines."""
    copies: dict[tuple[str, str], list[int]] = {}  # copies, replaced since, identical to their replacement
    for aside in sorted(runs_dir.glob("*/.*.replaced-*")):
        row = copies.setdefault((aside.parent.name, made_by(aside) or "not recorded"), [0, 0, 0])
        row[0] += 1
        now = aside.with_name(aside.name[1:].rsplit(".replaced-", 1)[0])
        if (now / "eval.json").exists():
            row[1] += 1
            row[2] += same_but_wall_time(aside, now)
    if not copies:
        return []
    lines = ["", "## Runs set aside", "",
             "Older copies kept beside the runs that replace them (hidden `.<run>.replaced-<time>` directories, "
             "committed; no table reads them): a run re-run at another training code, or with another command. "
             "*Identical*: of the copies whose run has been made again, those whose `eval.json`, `eval_curve.csv` "
             "and `metrics.csv` equal the new run's in every value but wall time.", "",
             "| sweep | copies | made by training code | made again | identical |", "|---|---|---|---|---|"]
    return lines + [f"| {sweep} | {n} | {code} | {again} | {same} |"
                    for (sweep, code), (n, again, same) in copies.items()]


def same_but_wall_time(a: Path, b: Path) -> bool:
    """Whether two runs' ``eval.json``, ``eval_curve.csv`` and ``metrics.csv`` agree in every value but
    ``wall_time`` (one code, one command: a deterministic run made twice)."""
    try:
        ea, eb = (json.loads((p / "eval.json").read_text()) for p in (a, b))
        if {k: v for k, v in ea.items() if k != "wall_time"} != {k: v for k, v in eb.items() if k != "wall_time"}:
            return False
        for name in ("eval_curve.csv", "metrics.csv"):
            ra, rb = ([{k: v for k, v in row.items() if k != "wall_time"}
                       for row in csv.DictReader((p / name).read_text().splitlines())] for p in (a, b))
            if ra != rb:
                return False
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError):
        return False
    return True


def _cost_key(run: PlannedRun) -> tuple[str, str, str]:
    """(algorithm, model, env kind) of a planned run: what its training time mostly depends on."""
    got = dict(o.split("=", 1) for o in run.overrides)
    return got.get("algo", "dqn"), got.get("model", ""), _env_kind(got.get("env", ""))


@functools.cache
def _env_kind(env: str) -> str:
    """The family an env config extends (``env/s_shape.yaml`` -> ``maze``), read once per env."""
    from osfd_torchrl.training.config import CONFIG_DIR

    try:
        defaults = (yaml.safe_load((CONFIG_DIR / "env" / f"{env}.yaml").read_text()) or {}).get("defaults", [])
    except (OSError, yaml.YAMLError, AttributeError):
        defaults = []
    return next((d for d in defaults if isinstance(d, str) and d != "_self_"), env)


def _wall_time(path: Path) -> float:
    try:
        return float(json.loads((path / "eval.json").read_text()).get("wall_time", 0.0))
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError, TypeError, ValueError):
        return 0.0


def _shown(path: Path) -> str:
    path = path.resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--edition", type=int, default=2,
                        help="2: the second edition (finished); 3: the third (study/third_edition/plan.yaml)")
    parser.add_argument("--runs", default=None, help="finished runs' small files (committed; default: the edition's)")
    parser.add_argument("--work", default=str(ROOT / "multirun" / "reproduce"), help="runs train here")
    parser.add_argument("--out", default=None, help="the report (default: the edition's)")
    parser.add_argument("--only", default=None, help="comma-separated sweeps (default: the edition's, all)")
    parser.add_argument("--where", default="", help="only runs with these overrides, e.g. env=s_shape,model=osfd")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time")
    parser.add_argument("--seeds", type=int, default=None,
                        help="seeds per cell, every cell (default: the configs' own and reproduce_more_seeds.yaml's)")
    parser.add_argument("--max-hours", type=float, default=None, help="start no run after this many hours")
    parser.add_argument("--launcher", default="local", help="local, or a Hydra launcher (submitit_slurm, ...)")
    parser.add_argument("--random-episodes", type=int, default=RANDOM_EPISODES,
                        help="episodes of the random-policy baseline per env cell")
    parser.add_argument("--report-only", action="store_true", help="only rebuild the report from finished runs")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides passed to every run")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        raise SystemExit(f"error: --jobs must be >= 1, got {args.jobs}")
    if args.seeds is not None and args.seeds < 1:
        raise SystemExit(f"error: --seeds must be >= 1, got {args.seeds}")
    if args.random_episodes < 1:
        raise SystemExit(f"error: --random-episodes must be >= 1, got {args.random_episodes}")
    if args.max_hours is not None and args.max_hours <= 0:
        raise SystemExit(f"error: --max-hours must be > 0, got {args.max_hours}")
    ed = edition(args.edition)
    if args.edition == 3 and args.seeds is not None:
        raise SystemExit("error: --seeds: the third edition runs the plan's seeds, no other number")
    names = [n.strip() for n in (args.only or ",".join(ed.sweeps)).split(",") if n.strip()]
    if cut := sorted({c.sweep for c in ed.cuts} & set(names)):
        raise SystemExit(f"error: --only {', '.join(cut)}: cut from the plan for cost (study/third_edition/cuts.yaml); "
                         f"this edition runs {', '.join(ed.sweeps)}")
    planned = plan(names, args.seeds, tuple(args.overrides), more_seeds=ed.more_seeds)  # a typo fails here
    runs_dir = Path(args.runs) if args.runs else ed.runs
    code = None
    if ed.one_code:
        from osfd_torchrl.training.provenance import training_code_digest

        code = training_code_digest()
    where = select(planned, args.where)
    if not args.report_only:
        if ed.one_code:
            check_tuned(where)
        todo = [r for r in where if not is_done(r, runs_dir, code=code)]
        print(f"[reproduce] {len(where) - len(todo)} of {len(where)} runs done; {len(todo)} to run", flush=True)
        left = run_all(todo, args, runs_dir, code)
        if left:
            print(f"[reproduce] --max-hours {args.max_hours} reached: {len(left)} runs left for the next part",
                  flush=True)
    out = Path(args.out) if args.out else ed.out
    out.mkdir(parents=True, exist_ok=True)
    all_planned = plan(list(ed.sweeps), args.seeds, tuple(args.overrides), more_seeds=ed.more_seeds)
    (out / "progress.md").write_text(progress_markdown(all_planned, runs_dir, code=code, cuts=ed.cuts))
    if not runs_dir.exists() or not any(runs_dir.rglob("eval.json")):
        print(f"[reproduce] no finished run under {runs_dir}: no report", flush=True)
        return
    random_baselines(runs_dir, args.random_episodes)
    subprocess.run([sys.executable, "-m", "osfd_torchrl.report", _shown(runs_dir), "--out", str(out)],
                   cwd=ROOT, check=True)
    from paper import write_comparison

    # the second edition's seeds came in two stages (more where unresolved); the third's are all planned at once
    path = write_comparison(runs_dir, out, previous=edition(2).runs if args.edition == 3 else None,
                            staged=ed.more_seeds is not None, cut=cuts_markdown(ed.cuts),
                            status=plan_status(all_planned, runs_dir, code) if ed.one_code else "")
    print(f"[reproduce] progress: {out / 'progress.md'}; comparison with the paper: {path}")


if __name__ == "__main__":
    main()
