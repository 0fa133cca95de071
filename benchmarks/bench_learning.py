"""Learning benchmark: DQN on Maze-U-shape (radius 1) for ann, osfd, snn (T=4) and drqn, same budget.

Runs one Hydra multirun (joblib launcher, 2 jobs in parallel) of 3 seeds per family, then prints the
final deterministic evaluation (20 episodes per run): success rate and return, mean and std over
seeds, with the wall time each run took.

Usage: python benchmarks/bench_learning.py [--frames 10000] [--env u_shape] [--seeds 0,1,2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).parents[1]


def sd(values: list[float]) -> float:
    return statistics.pstdev(values) if len(values) > 1 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=10000)
    parser.add_argument("--env", default="u_shape")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--models", default="ann,osfd,snn,drqn")
    parser.add_argument("--out", default=str(ROOT / "multirun" / "bench_learning"))
    args = parser.parse_args()
    out = Path(args.out)
    if not any(out.rglob("eval.json")):
        cmd = [sys.executable, "-m", "osfd_torchrl.train", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
               f"model={args.models}", f"seed={args.seeds}", f"env={args.env}", "env.radius=1", "algo=dqn",
               f"total_frames={args.frames}", "logger.progress=false", f"hydra.sweep.dir={out}"]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=True)
    by_model = defaultdict(list)
    for path in sorted(out.rglob("eval.json")):
        res = json.loads(path.read_text())
        by_model[res["model"]].append(res)
    print(f"\nDQN on {args.env}, radius 1, {args.frames} frames per run; final greedy evaluation, 20 episodes per run")
    print(f"{'model':<8}{'seeds':>6}{'success rate':>18}{'return':>20}{'wall time/run (s)':>20}")
    for model in args.models.split(","):
        runs = by_model.get(model, [])
        if not runs:
            print(f"{model:<8}{0:>6}  (no finished run)")
            continue
        succ = [r.get("success_rate", float("nan")) for r in runs]
        ret = [r["mean"] for r in runs]
        wall = [r["wall_time"] for r in runs]
        print(f"{model:<8}{len(runs):>6}{statistics.mean(succ):>11.1%} ± {sd(succ):.1%}"
              f"{statistics.mean(ret):>12.3f} ± {sd(ret):.3f}{statistics.mean(wall):>16.0f}")


if __name__ == "__main__":
    main()
