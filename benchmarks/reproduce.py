"""The reproduction study (``make reproduce``): the paper's tables re-run at a CPU-sized budget.

Runs the Hydra sweeps under ``conf/reproduce/`` one after the other (joblib launcher, ``--jobs`` runs at a
time), then builds the report (``python -m osfd_torchrl.report``) and the side-by-side comparison with the
paper's numbers (``comparison.md``) into ``--out``. A sweep whose runs have all finished is skipped, so an
interrupted study continues where it stopped (an unfinished sweep is re-run whole).

Usage:
    python benchmarks/reproduce.py                          # the study as committed (5 seeds, ~2 h on 2 cores)
    python benchmarks/reproduce.py --seeds 10 --launcher slurm --jobs 64 hydra.launcher.partition=cpu
    python benchmarks/reproduce.py --only maze_dqn,maze_tau --report-only
Extra ``key=value`` arguments are passed to every sweep (Hydra overrides).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
# Most informative first: if the study is cut short, the headline tables are complete.
SWEEPS = ("maze_dqn", "pacman_radius", "maze_tau", "ppo", "pacman_noise", "pacman_small", "pacman_tau", "dmlab_ppo")


def sweep_params(name: str) -> dict[str, str]:
    """The ``hydra.sweeper.params`` of one sweep config."""
    path = ROOT / "conf" / "reproduce" / f"{name}.yaml"
    if not path.exists():
        valid = ", ".join(SWEEPS)
        raise SystemExit(f"error: no sweep config {path.relative_to(ROOT)} (valid sweeps: {valid})")
    return {k: str(v) for k, v in yaml.safe_load(path.read_text())["hydra"]["sweeper"]["params"].items()}


def expected_runs(params: dict[str, str]) -> int:
    """Number of jobs of a basic-sweeper product: ``range(n)`` counts n, ``a,b,c`` counts 3."""
    total = 1
    for value in params.values():
        m = re.fullmatch(r"range\((\d+)\)", value.strip())
        total *= int(m.group(1)) if m else len(value.split(","))
    return total


def finished_runs(sweep_dir: Path) -> int:
    return sum(1 for _ in sweep_dir.glob("*/eval.json"))


def run_sweep(name: str, sweep_dir: Path, args: argparse.Namespace) -> None:
    params = sweep_params(name)
    overrides = list(args.overrides)
    if args.seeds is not None:
        params["seed"] = f"range({args.seeds})"
        overrides.append(f"seed=range({args.seeds})")
    want = expected_runs(params)
    if sweep_dir.exists() and finished_runs(sweep_dir) >= want:
        print(f"[reproduce] {name}: {want} runs already finished in {sweep_dir}, skipped", flush=True)
        return
    if sweep_dir.exists():  # interrupted: Hydra cannot skip finished jobs, so the sweep starts over
        shutil.rmtree(sweep_dir)
    launcher = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"] if args.launcher == "joblib" else \
        [f"hydra/launcher={args.launcher}"]
    cmd = [sys.executable, "-m", "osfd_torchrl.train", "-m", f"+reproduce={name}", *launcher,
           f"hydra.sweep.dir={sweep_dir}", *overrides]
    print(f"[reproduce] {name}: {want} runs: {' '.join(cmd[1:])}", flush=True)
    start = time.time()
    subprocess.run(cmd, cwd=ROOT, check=True)
    print(f"[reproduce] {name}: done in {(time.time() - start) / 60:.1f} min, "
          f"{finished_runs(sweep_dir)}/{want} runs finished", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", default=str(ROOT / "multirun" / "reproduce"), help="sweep directories go here")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "reproduction"))
    parser.add_argument("--only", default=",".join(SWEEPS), help="comma-separated sweeps (default: all)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (joblib launcher)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell (default: the configs' 5)")
    parser.add_argument("--launcher", default="joblib", help="joblib | slurm | submitit_local")
    parser.add_argument("--report-only", action="store_true", help="only rebuild the report from finished runs")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides passed to every sweep")
    args = parser.parse_args()
    if args.jobs < 1:
        raise SystemExit(f"error: --jobs must be >= 1, got {args.jobs}")
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    for name in names:
        sweep_params(name)  # fail on a typo before hours of compute
    runs = Path(args.runs)
    if not args.report_only:
        start = time.time()
        for name in names:
            run_sweep(name, runs / name, args)
        print(f"[reproduce] all sweeps done in {(time.time() - start) / 60:.1f} min", flush=True)
    shown = runs.resolve().relative_to(ROOT) if runs.resolve().is_relative_to(ROOT) else runs  # the report names it
    subprocess.run([sys.executable, "-m", "osfd_torchrl.report", str(shown), "--out", args.out], cwd=ROOT, check=True)
    from osfd_torchrl.report.paper import write_comparison

    path = write_comparison(runs, Path(args.out))
    print(f"[reproduce] comparison with the paper: {path}")


if __name__ == "__main__":
    main()
