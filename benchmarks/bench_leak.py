"""Does the leak adapt, and does a fresh network fire? (the adaptive-leak issue's measurements)

1. ``firing at init <env> <init> <layer>: X``: the firing rate of each LIF layer of a fresh OSFD grid net
   over a 300-step random-policy episode of Maze S and Pac-Man mediumClassic (r=1), membranes carried, with
   PyTorch's init (``default``) and with ``model.init=firing`` (each layer scaled on the first 256 steps).
2. ``tau spread at init <env> <reading>: X``: the 5-95% range of layer 0's tau over the same episode, for
   the library's default reading and the editions' (``current_bias``, uncentred), and their ratio.
3. ``tau spread <env> seed <s> <layer>: X``: the 5-95% range of tau over the final evaluation of a trained
   default OSFD-DQN run (study budget: 50k frames), one per ``--seeds`` seed, trained here into ``--out``
   (skipped with ``--no-train``; a run already there is read, not retrained).

Usage: python benchmarks/bench_leak.py [--seeds 100,101,102] [--envs s_shape] [--no-train]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import warnings
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
ENVS = {"s_shape": ("maze:s_shape", 4), "mediumClassic": ("pacman:mediumClassic", 5)}
LEGACY = {"psi": "current_bias", "cos_center": 0.0}


def episode(name: str, steps: int = 300) -> torch.Tensor:
    from osfd_torchrl.envs import make_env

    env = make_env(name, num_envs=1, seed=0, radius=1)
    torch.manual_seed(0)
    td = env.rollout(steps, break_when_any_done=False)
    return td["observation"].reshape(steps, *td["observation"].shape[-3:])


def spread(tau: torch.Tensor) -> float:
    return (tau.quantile(0.95) - tau.quantile(0.05)).item()


def at_init() -> None:
    from osfd_torchrl import make_model
    from osfd_torchrl.models.firing_init import calibrate_firing
    from osfd_torchrl.modules.diagnostics import trajectory_activity

    for env, (name, n_actions) in ENVS.items():
        obs = episode(name)
        for init in ("default", "firing"):
            torch.manual_seed(1)
            core = make_model("osfd", obs.shape[1:], n_actions, backbone="grid")
            if init == "firing":
                calibrate_firing(core, obs[:256])
            for i, layer in enumerate(trajectory_activity(core, obs)):
                print(f"firing at init {env} {init} l{i}: {layer['rate'].mean().item():.4f}")
        spreads = {}
        for reading, leak in (("default", {}), ("current_bias", LEGACY)):
            torch.manual_seed(1)
            core = make_model("osfd", obs.shape[1:], n_actions, backbone="grid", **leak)
            spreads[reading] = spread(trajectory_activity(core, obs)[0]["tau"][1:])
            print(f"tau spread at init {env} {reading}: {spreads[reading]:.3f}")
        print(f"tau spread at init ratio default/current_bias {env}: "
              f"{spreads['default'] / max(spreads['current_bias'], 1e-9):.2f}")


def trained(envs: list[str], seeds: list[int], out: Path, train: bool) -> None:
    for env in envs:
        for seed in seeds:
            run = out / f"{env}-seed{seed}"
            if not (run / "eval.json").exists():
                if not train:
                    continue
                cmd = [sys.executable, "-m", "osfd_torchrl.train", "+reproduce=maze_dqn" if env != "mediumClassic"
                       else "+reproduce=pacman_dqn", f"env={env}", "model=osfd", f"seed={seed}",
                       f"hydra.run.dir={run}"]
                subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            ev = json.loads((run / "eval.json").read_text())
            if "layers" not in ev:  # trained before eval.json recorded them: the same episodes, re-evaluated
                subprocess.run([sys.executable, "-m", "osfd_torchrl.evaluate", str(run)], cwd=ROOT, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                ev = json.loads(next((run / "evaluate").glob("seed*.json")).read_text())
            for layer, v in ev["layers"]["lif"].items():
                q = v["tau_quantiles"]
                print(f"tau spread {env} seed {seed} {layer}: {q['q95'] - q['q05']:.3f} "
                      f"(tau {q['q05']:.2f}-{q['q95']:.2f}, firing {v['rate_mean']:.3f}; "
                      f"greedy return {ev['mean']:.3f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="100,101,102")
    parser.add_argument("--envs", default="s_shape")
    parser.add_argument("--out", default=str(ROOT / "multirun" / "bench_leak"))
    parser.add_argument("--no-train", action="store_true")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    at_init()
    trained([e for e in args.envs.split(",") if e], [int(s) for s in args.seeds.split(",") if s], Path(args.out),
            not args.no_train)


if __name__ == "__main__":
    main()
