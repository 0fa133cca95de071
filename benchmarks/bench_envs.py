"""Environment speed, measured in one run (single process, random actions).

Maze: raw PointMaze physics steps/s (frame_skip 1, Gymnasium-Robotics) beside our decisions/s
(each decision = ``frame_skip`` physics steps inside MuJoCo + the egocentric observation), then the
batched TorchRL env (``BatchedMazeEnv``, ``--maze-boards`` boards) in aggregate decisions/s against
``MazeEnv``'s, for the engine alone (``_step``) and through TorchRL (``step_and_maybe_reset``).
Pac-Man: the per-step reference rules (gymnasium env) beside the batched engine, alone and as the
TorchRL env, aggregate steps/s over ``--batch`` boards. Ends with lines such as

    ratio pacman batched-torchrl/reference mediumClassic: 7.1
    ratio maze batched-torchrl/gym u_shape: 2.0

Usage: python benchmarks/bench_envs.py [--seconds 1.0] [--batch 256]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from tensordict import TensorDict

from osfd_torchrl.envs import LAYOUT_NAMES, MAZE_TASKS, BatchedMazeEnv, MazeEnv, PacmanEnv, PacmanTorchEnv
from osfd_torchrl.envs.maze.maps import MAZE_TASKS as MAPS
from osfd_torchrl.envs.pacman.batched import BatchedPacman
from osfd_torchrl.envs.pacman.layout import load_layout


def rate(step, seconds: float, per_call: int = 1) -> float:
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            step()
        n += 50
    return n * per_call / (time.perf_counter() - start)


def gym_loop(env, seed=0):
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def step():
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--maze-boards", type=int, default=16)
    args = parser.parse_args()
    torch.set_num_threads(1)
    from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

    print("maze (decision = frame_skip 25 physics steps)")
    print(f"{'task':<15}{'PointMaze raw physics/s':>25}{'our decisions/s':>17}{'= physics/s':>13}")
    for task in MAZE_TASKS:
        raw = PointMazeEnv(maze_map=MAPS[task], continuing_task=True)
        raw_rate = rate(gym_loop(raw), args.seconds)
        ours = rate(gym_loop(MazeEnv(task)), args.seconds)
        print(f"{task:<15}{raw_rate:>25.0f}{ours:>17.0f}{ours * 25:>13.0f}")

    n = args.maze_boards
    print(f"\nbatched maze ({n} boards of one BatchedMazeEnv; aggregate decisions/s)")
    print(f"{'task':<15}{'MazeEnv.step/s':>16}{'batched _step/s':>17}{'TorchRL step/s':>16}{'TorchRL/gym':>13}")
    maze_ratios = {}
    for task in MAZE_TASKS:
        gym_rate = rate(gym_loop(MazeEnv(task)), args.seconds)
        env = BatchedMazeEnv(task, num_envs=n, seed=0)
        actions = [env.action_spec.rand() for _ in range(64)]
        k = [0]
        env.reset()

        def raw_step(env=env, actions=actions, k=k):  # the engine alone: physics, windows, partial resets
            k[0] += 1
            out = env._step(TensorDict({"action": actions[k[0] % 64]}, env.batch_size))
            if out["done"].any():
                env._reset(TensorDict({"_reset": out["done"]}, env.batch_size))

        raw_rate = rate(raw_step, args.seconds, n)
        state = {"td": env.reset()}

        def env_step(env=env, state=state, actions=actions, k=k):
            k[0] += 1
            state["td"]["action"] = actions[k[0] % 64]
            state["td"] = env.step_and_maybe_reset(state["td"])[1]

        env_rate = rate(env_step, args.seconds, n)
        maze_ratios[task] = env_rate / gym_rate
        print(f"{task:<15}{gym_rate:>16.0f}{raw_rate:>17.0f}{env_rate:>16.0f}{maze_ratios[task]:>12.1f}x")

    print(f"\npac-man (random Pac-Man, random ghosts; batched: {args.batch} boards)")
    print(f"{'layout':<17}{'reference/s':>12}{'batched engine/s':>18}{'TorchRL env/s':>15}{'env/ref':>9}")
    ratios = {}
    for name in LAYOUT_NAMES:
        ref = rate(gym_loop(PacmanEnv(name)), args.seconds)
        eng = BatchedPacman(load_layout(name), args.batch)
        rng = np.random.default_rng(0)

        def eng_step(eng=eng, rng=rng):
            _, over = eng.step(rng.integers(0, 5, eng.B), rng.random((eng.B, eng.G)))
            if over.any():
                eng.reset(over)

        eng_rate = rate(eng_step, args.seconds, args.batch)
        env = PacmanTorchEnv(name, num_envs=args.batch, seed=0)
        state = {"td": env.reset()}

        def env_step(env=env, state=state):
            td = state["td"]
            td["action"] = env.action_spec.rand()
            state["td"] = env.step_and_maybe_reset(td)[1]

        env_rate = rate(env_step, args.seconds, args.batch)
        ratios[name] = env_rate / ref
        print(f"{name:<17}{ref:>12.0f}{eng_rate:>18.0f}{env_rate:>15.0f}{ratios[name]:>8.1f}x")
    print()
    for name, r in ratios.items():
        print(f"ratio pacman batched-torchrl/reference {name}: {r:.1f}")
    for task, r in maze_ratios.items():
        print(f"ratio maze batched-torchrl/gym {task}: {r:.1f}")


if __name__ == "__main__":
    main()
