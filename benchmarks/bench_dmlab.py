"""MiniWorld stand-ins for DeepMind Lab: env steps/s per level and image-PPO training frames/s, ann vs osfd.

1. Steps/s of each level's gymnasium env (random actions, resets included; software EGL rendering)
   and of the TorchRL env the training uses (``make_env("dmlab:<level>")``: float [3, H, W] images).
2. The PPO loop of ``osfd_torchrl.train`` (collector, GAE, ClipPPOLoss, optimizer) with the paper's
   image net, osfd against ann, measured after a warm-up batch in one run.

Ends with lines such as ``ratio osfd/ann ppo image frames/s: 0.85``.
Usage: python benchmarks/bench_dmlab.py [--steps 300] [--frames 1024] [--obs-size 64]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from bench_training import cfg_of, loop_rate

from osfd_torchrl.envs import DMLAB_IDS, make_env


def gym_rate(env_id: str, steps: int, obs_size: int) -> float:
    env = gym.make(env_id, obs_size=obs_size)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(3)))
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def torchrl_rate(level: str, steps: int, obs_size: int) -> float:
    env = make_env(f"dmlab:{level}", seed=0, obs_size=obs_size)
    env.rollout(10, break_when_any_done=False)
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--frames", type=int, default=1024, help="PPO frames measured after one warm-up batch")
    parser.add_argument("--obs-size", type=int, default=64)
    parser.add_argument("--level", default="nav_maze_static", help="level of the PPO measurement")
    args = parser.parse_args()
    torch.set_num_threads(1)

    print(f"env steps/s ({args.obs_size}x{args.obs_size} RGB, random actions, resets included, one thread)")
    print(f"{'level':<24}{'gymnasium':>12}{'TorchRL env':>14}")
    for level, env_id in DMLAB_IDS.items():
        print(f"{level:<24}{gym_rate(env_id, args.steps, args.obs_size):>12.0f}"
              f"{torchrl_rate(level, args.steps, args.obs_size):>14.0f}", flush=True)

    rates = {}
    batch = 8 * 64  # the PPO config's num_envs x rollout_len
    for family in ("ann", "osfd"):
        cfg = cfg_of("algo=ppo", f"model={family}", "env=dmlab", f"env.level={args.level}",
                     f"env.obs_size={args.obs_size}", "logger.progress=false")
        rates[family] = loop_rate(cfg, args.frames, batch)
        print(f"PPO {family} on {args.level}: {rates[family]:.1f} frames/s (image net, 8 envs x 64 steps, "
              "10 epochs)", flush=True)
    print(f"ratio osfd/ann ppo image frames/s: {rates['osfd'] / rates['ann']:.2f}")


if __name__ == "__main__":
    main()
