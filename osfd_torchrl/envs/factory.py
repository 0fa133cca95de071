"""One factory from a name plus options to the TorchRL env the training code uses.

Names:
- ``maze:<task>`` (``maze:u_shape``, ``maze:spiral``, ...): ``MazeEnv`` through ``GymWrapper``,
  with ``info["success"]`` read into the tensordict; ``num_envs > 1`` gives the native batched
  ``BatchedMazeEnv`` (``batch_size=[num_envs]``, board i seeded with ``seed + i``: the episodes of
  ``num_envs`` one-env makes), or a ``ParallelEnv`` of one-env makes with ``parallel=True``.
- ``pacman:<layout>`` (``pacman:mediumClassic``, a layout file path after the colon also works):
  the native batched ``PacmanTorchEnv`` with ``batch_size=[num_envs]``.
- ``dmlab:<level>`` (``dmlab:nav_maze_static``, ...): a MiniWorld stand-in for a DeepMind Lab task
  (``envs.dmlab``), rendered headless through EGL; images become float ``[C, H, W]`` in [0, 1]
  (``ToTensorImage``), ``frame_stack=k`` stacks the last k frames along C (``CatFrames``).
- any other string: a gymnasium id. One with a float32 ``Box`` observation and a ``Discrete`` action
  (``CartPole-v1``, ``Acrobot-v1``) becomes the native ``BatchedGymEnv`` of ``num_envs`` copies
  (``batch_size=[num_envs]``, copy i seeded ``seed + i``; tested step for step against ``GymEnv``);
  any other (``osfd/Maze-Room-v0``, ``Pendulum-v1``) goes through ``GymEnv``, with ``num_envs > 1``
  one gymnasium ``SyncVectorEnv`` (a ``ParallelEnv`` with ``parallel=True``).

Every env gets ``InitTracker`` (the ``is_init`` key the spiking core needs), ``StepCounter`` and
``RewardSum``, except the native batched envs (maze, Pac-Man, gymnasium), which write ``is_init``,
``step_count`` and ``episode_reward`` themselves (``envs/native.py``; no transform per step);
float64 observations become float32.
"""

from __future__ import annotations

import functools
from typing import Any

import torch
from torchrl.data import Categorical, Composite
from torchrl.envs import (
    CatFrames,
    Compose,
    DoubleToFloat,
    EnvBase,
    GymEnv,
    GymWrapper,
    InitTracker,
    ParallelEnv,
    RenameTransform,
    RewardSum,
    SerialEnv,
    StepCounter,
    ToTensorImage,
    TransformedEnv,
)
from torchrl.envs.gym_like import default_info_dict_reader

from ..extras import require_extra
from .dmlab import LEVEL_NAMES
from .gym_batched import BatchedGymEnv, supports
from .kinds import ENV_KINDS, FACTORY_KINDS
from .maze.maps import MAZE_TASKS
from .pacman.torchrl_env import PacmanTorchEnv


def _with_success(gym_env, seed: int | None) -> EnvBase:
    """``GymWrapper`` that reads ``info["success"]`` into the tensordict (the key and shape of Pac-Man's)."""
    env = GymWrapper(gym_env)
    spec = Composite(success=Categorical(2, (1,), dtype=torch.bool))
    env.set_info_dict_reader(default_info_dict_reader(["success"], spec=spec))
    if seed is not None:
        env.set_seed(seed)
    return env


def _maze_env(task: str, seed: int | None, options: dict[str, Any]) -> EnvBase:
    from .maze.env import MazeEnv  # MuJoCo: the maze extra (checked by make_env)

    return _with_success(MazeEnv(task, **options), seed)


def _dmlab_env(level: str, seed: int | None, options: dict[str, Any]) -> EnvBase:
    import gymnasium as gym

    from .registry import DMLAB_IDS

    return _with_success(gym.make(DMLAB_IDS[level], **options), seed)


def _gym_env(env_id: str, seed: int | None, options: dict[str, Any]) -> EnvBase:
    env = GymEnv(env_id, **options)
    if seed is not None:
        env.set_seed(seed)
    return env


def _gym_vector_env(env_id: str, num_envs: int, seed: int | None, options: dict[str, Any]) -> EnvBase:
    """``num_envs`` copies in one gymnasium ``SyncVectorEnv``: one tensordict step for all of them.

    The sub-envs reset themselves (same-step autoreset, the mode TorchRL accepts); TorchRL still runs
    the transforms' partial reset for them, so ``is_init`` is set and primed states are zero there.
    """
    import gymnasium as gym

    vec = gym.vector.SyncVectorEnv([functools.partial(gym.make, env_id, **options)] * num_envs,
                                   autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    env = GymWrapper(vec)
    if seed is not None:
        env.set_seed(seed)
    return env


def make_env(name: str, *, num_envs: int = 1, seed: int | None = 0, parallel: bool = False,
             **options: Any) -> TransformedEnv:
    """Build the TorchRL env called ``name`` (see the module docstring) with the standard transforms."""
    if int(num_envs) != num_envs or num_envs < 1:
        raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
    kind, _, arg = name.partition(":")
    if kind in ENV_KINDS and ENV_KINDS[kind].extra and arg:
        require_extra(ENV_KINDS[kind].extra, f"env {name!r}")  # one line naming the extra, before anything is built
    frame_stack = int(options.pop("frame_stack", 1) or 1) if kind == "dmlab" else 1
    if frame_stack < 1:
        raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
    native = False  # the base env writes is_init, step_count and episode_reward itself
    if kind == "pacman" and arg:
        base: EnvBase = PacmanTorchEnv(arg, num_envs=num_envs, seed=seed, **options)
        native = True
    elif kind == "maze" and arg and num_envs > 1 and not parallel:
        if options.get("render_mode") is not None:
            raise ValueError(f"render_mode={options['render_mode']!r}: rendering needs num_envs=1 "
                             f"(the batched maze of num_envs={num_envs} boards does not render)")
        options.pop("render_mode", None)
        from .maze.batched import BatchedMazeEnv

        base = BatchedMazeEnv(arg, num_envs=int(num_envs), seed=seed, **options)
        native = True
    elif kind not in FACTORY_KINDS and not parallel and supports(name, options):
        base = BatchedGymEnv(name, num_envs=int(num_envs), seed=seed, **options)
        native = True
    else:
        if kind == "maze" and arg:
            if arg not in MAZE_TASKS:
                raise ValueError(f"unknown maze task {arg!r}; valid tasks: {', '.join(MAZE_TASKS)}")
            build = functools.partial(_maze_env, arg)
        elif kind == "dmlab" and arg:
            if arg not in LEVEL_NAMES:
                raise ValueError(f"unknown dmlab level {arg!r}; valid levels: {', '.join(LEVEL_NAMES)}")
            build = functools.partial(_dmlab_env, arg)
        elif kind in FACTORY_KINDS:
            raise ValueError(f"{name!r}: give the task after the colon, e.g. 'maze:u_shape', 'pacman:mediumClassic' "
                             "or 'dmlab:nav_maze_static'")
        else:
            build = functools.partial(_gym_env, name)
        if num_envs == 1:
            base = build(seed, options)
        elif kind not in FACTORY_KINDS and not parallel:
            base = _gym_vector_env(name, num_envs, seed, options)
        else:
            fns = [functools.partial(build, None if seed is None else seed + i, options) for i in range(num_envs)]
            base = (ParallelEnv if parallel else SerialEnv)(num_envs, fns)
    env = TransformedEnv(base, Compose() if native else Compose(InitTracker(), StepCounter(), RewardSum()))
    if kind == "dmlab":
        # GymWrapper calls a uint8 image "pixels"; the models read "observation"
        env.append_transform(RenameTransform(in_keys=["pixels"], out_keys=["observation"]))
        env.append_transform(ToTensorImage(in_keys=["observation"]))
        if frame_stack > 1:
            env.append_transform(CatFrames(frame_stack, dim=-3, in_keys=["observation"]))
    obs_spec = env.observation_spec.get("observation", None)
    if obs_spec is not None and obs_spec.dtype == torch.float64:
        env.append_transform(DoubleToFloat())
    return env
