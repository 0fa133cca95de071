"""Training-loop speed and replay memory, measured in one run (one thread, after warm-up).

1. DQN and PPO frames/s of osfd against ann (same widths) on Maze-U-shape: the whole loop of
   ``osfd_torchrl.train`` (collector, replay, loss, optimizer, target update) without evaluation.
2. Our DQN on CartPole against Stable-Baselines3's DQN with the same network ([64, 64]), buffer
   (50k), update ratio (one update per 4 frames), batch (32) and learning start (300 frames); both
   with one env and with 8 envs (ours: one native BatchedGymEnv, ``collector.num_envs=8``;
   SB3: its DummyVecEnv, two updates per step of the 8 envs).
   Ours runs on the native ``BatchedGymEnv`` (CartPole has a float32 Box observation and Discrete
   actions); the same loop on the ``GymEnv`` path with the three transforms it replaces is measured
   beside it (``ratio native/gymenv ...``).
3. Replay memory per stored transition for each family, float32 state and float16 state.

Ends with lines such as ``ratio osfd/ann dqn frames/s: 0.91``.
Usage: python benchmarks/bench_training.py [--frames 3000] [--cartpole-only]
"""

from __future__ import annotations

import argparse
import time

import torch

from osfd_torchrl.algorithms.q_learning import cast_state
from osfd_torchrl.models import FAMILIES
from osfd_torchrl.training.builders import build_env
from osfd_torchrl.training.collectors import make_collector
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.learner import make_learner


def cfg_of(*overrides):
    return compose_config(*overrides)


def loop_rate(cfg, frames: int, warmup: int) -> float:
    """Frames/s of collection + updates, measured after ``warmup`` frames."""
    torch.manual_seed(0)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1, bool(cfg.algo.get("continuous", False))))
    collector = make_collector(cfg, learner.policy, frames + warmup)
    seen, start = 0, None
    for data in collector:
        seen += data.numel()
        learner.update(data, seen)
        if start is None and seen >= warmup:
            start, base = time.perf_counter(), seen
    collector.shutdown()
    return (seen - base) / (time.perf_counter() - start)


def sb3_rate(frames: int, num_envs: int = 1) -> float | None:
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        return None
    env = make_vec_env("CartPole-v1", n_envs=num_envs, seed=0)
    # one update per 4 frames: train_freq counts steps of the vectorized env (num_envs frames each)
    train_freq, gradient_steps = (4, 1) if num_envs == 1 else (1, num_envs // 4)
    model = DQN("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}, buffer_size=50_000, learning_starts=300,
                batch_size=32, train_freq=train_freq, gradient_steps=gradient_steps, target_update_interval=100,
                seed=0, verbose=0)
    model.learn(300)
    start = time.perf_counter()
    model.learn(frames, reset_num_timesteps=False)
    return frames / (time.perf_counter() - start)


def gymenv_path_rate(cfg, frames: int, warmup: int) -> float:
    """``loop_rate`` with gymnasium ids built through ``GymEnv`` + InitTracker/StepCounter/RewardSum
    (the path before ``BatchedGymEnv``): the baseline of the native env."""
    from osfd_torchrl.envs import factory

    native = factory.supports
    factory.supports = lambda *args, **kwargs: False
    try:
        return loop_rate(cfg, frames, warmup)
    finally:
        factory.supports = native


def bytes_per_transition(family: str, half: bool) -> float:
    cfg = cfg_of(f"model={family}", "env=u_shape", "collector.frames_per_batch=64", "total_frames=64")
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 64)
    data = next(iter(collector)).reshape(-1).select(*learner.replay_keys, strict=False)  # what replay stores
    collector.shutdown()
    if half:
        cast_state(data, learner.state_keys, torch.float16)
    total = sum(t.element_size() * t.numel() for t in data.values(True, True))
    return total / data.numel()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--cartpole-only", action="store_true", help="only part 2 (CartPole against SB3)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    common = ["logger.progress=false", "env=u_shape"]
    rates = {}
    for algo in () if args.cartpole_only else ("dqn", "ppo"):
        for model in ("ann", "osfd"):
            cfg = cfg_of(f"algo={algo}", f"model={model}", *common)
            rates[(algo, model)] = loop_rate(cfg, args.frames, 512 if algo == "ppo" else 400)
    if rates:
        print("training-loop frames/s on Maze-U-shape (2 hidden layers of 512, one thread)")
        for algo in ("dqn", "ppo"):
            print(f"  {algo}: ann {rates[(algo, 'ann')]:.0f}, osfd {rates[(algo, 'osfd')]:.0f}")
    cart = ["algo=dqn", "model=ann", "env=cartpole", "model.hidden_sizes=[64,64]", "logger.progress=false"]
    ours = loop_rate(cfg_of(*cart), args.frames * 2, 400)
    ours_vec = loop_rate(cfg_of(*cart, "collector.num_envs=8"), args.frames * 2, 400)
    old = gymenv_path_rate(cfg_of(*cart), args.frames * 2, 400)
    old_vec = gymenv_path_rate(cfg_of(*cart, "collector.num_envs=8"), args.frames * 2, 400)
    sb3, sb3_vec = sb3_rate(args.frames * 2), sb3_rate(args.frames * 2, 8)
    print(f"DQN on CartPole, MLP [64, 64], 1 update / 4 frames, batch 32: ours {ours:.0f} frames/s (one env), "
          f"{ours_vec:.0f} frames/s (collector.num_envs=8, one BatchedGymEnv), "
          + (f"Stable-Baselines3 {sb3:.0f} frames/s (one env), {sb3_vec:.0f} frames/s (8 envs)" if sb3
             else "Stable-Baselines3 not installed (pip install stable-baselines3 after the CPU torch)"))
    print(f"  the GymEnv path with the three transforms: {old:.0f} frames/s (one env), {old_vec:.0f} (8 envs)")
    print(f"ratio native/gymenv dqn cartpole frames/s: {ours / old:.2f} (one env), {ours_vec / old_vec:.2f} (8 envs)")
    if sb3:
        print(f"ratio ours/sb3 dqn cartpole frames/s: {ours / sb3:.2f}")
        print(f"ratio ours-8-envs/sb3-8-envs dqn cartpole frames/s: {ours_vec / sb3_vec:.2f}")
    if args.cartpole_only:
        return
    print("replay memory per stored transition (bytes), maze r=1 observation 6x3x3, widths 512:")
    mem = {}
    for fam in FAMILIES:
        if fam == "drqn":
            continue
        mem[fam] = (bytes_per_transition(fam, False), bytes_per_transition(fam, True))
        print(f"  {fam:<11} float32 state {mem[fam][0]:>8.0f}   float16 state {mem[fam][1]:>8.0f}")
    print()
    for algo in ("dqn", "ppo"):
        print(f"ratio osfd/ann {algo} frames/s: {rates[(algo, 'osfd')] / rates[(algo, 'ann')]:.2f}")
    if sb3:
        print(f"ratio ours-8-envs/sb3 dqn cartpole frames/s: {ours_vec / sb3:.2f}")
    print(f"ratio osfd fp16/fp32 replay bytes: {mem['osfd'][1] / mem['osfd'][0]:.2f}")


if __name__ == "__main__":
    main()
