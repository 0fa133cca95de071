"""Start-up: how long ``python -m osfd_torchrl.train`` takes to its first collected batch, against
``python -c "import torchrl"`` (the floor every TorchRL program pays), measured in one run.

The first batch is detected with the training's fault-injection hook (``OSFD_PAUSE_AT=collection@1``,
``osfd_torchrl/training/faults.py``): the process announces the point on stderr the moment its first
batch is collected (before anything is stored or trained) and is then killed. Each figure is the
median of ``--repeats`` fresh processes, interleaved. Ends with lines such as

    start-up train maze dqn first batch after import torchrl: 1.21 s

Usage: python benchmarks/bench_startup.py [--repeats 5] [--configs "env=maze" "env=pacman" ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

DEFAULT = ["env=maze", "env=pacman", "env=maze algo=ppo", "env=cartpole model=ann"]


def import_torchrl_s() -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import torchrl"], check=True)
    return time.perf_counter() - start


def first_batch_s(overrides: list[str]) -> float:
    """Seconds from spawning ``python -m osfd_torchrl.train`` to its first collected batch."""
    with tempfile.TemporaryDirectory() as run_dir:
        env = {**os.environ, "OSFD_PAUSE_AT": "collection@1"}
        cmd = [sys.executable, "-m", "osfd_torchrl.train", *overrides, "logger.progress=false",
               f"hydra.run.dir={run_dir}"]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
        try:
            for line in proc.stderr:
                if line.startswith("osfd: paused at collection"):
                    return time.perf_counter() - start
            raise RuntimeError(f"{' '.join(cmd)} ended (rc {proc.wait()}) before its first batch")
        finally:
            proc.kill()
            proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--configs", nargs="+", default=DEFAULT, help="override strings, one per config")
    args = ap.parse_args()
    floor, runs = [], {c: [] for c in args.configs}
    for _ in range(args.repeats):
        floor.append(import_torchrl_s())
        for c in args.configs:
            runs[c].append(first_batch_s(c.split()))
    base = statistics.median(floor)
    print(f"python -c 'import torchrl': {base:.2f} s (median of {args.repeats})")
    lines = []
    for c, ts in runs.items():
        t = statistics.median(ts)
        print(f"train {c}: first batch at {t:.2f} s, {t - base:.2f} s after import torchrl")
        lines.append(f"start-up train {c} first batch after import torchrl: {t - base:.2f} s")
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
