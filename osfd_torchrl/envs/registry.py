"""Gymnasium ids under ``osfd/``: one per maze task and per Pac-Man layout (options as kwargs).

    gymnasium.make("osfd/Maze-UShape-v0", radius=2)
    gymnasium.make("osfd/Pacman-mediumClassic-v0", radius=1, noise=0.3)
    gymnasium.make("osfd/DMLab-NavMazeStatic-v0", obs_size=84)   # MiniWorld, headless EGL
"""

from __future__ import annotations

import gymnasium as gym

from .dmlab import LEVEL_CLASSES
from .maze.maps import MAZE_TASKS
from .pacman.layout import LAYOUT_NAMES

MAZE_IDS = {task: "osfd/Maze-" + "".join(p.capitalize() for p in task.split("_")) + "-v0" for task in MAZE_TASKS}
PACMAN_IDS = {name: f"osfd/Pacman-{name}-v0" for name in LAYOUT_NAMES}
DMLAB_IDS = {name: f"osfd/DMLab-{cls}-v0" for name, cls in LEVEL_CLASSES.items()}


def register_envs() -> None:
    """Register every id (idempotent; runs on ``import osfd_torchrl.envs``)."""
    for task, env_id in MAZE_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="osfd_torchrl.envs.maze.env:MazeEnv", kwargs={"task": task},
                         disable_env_checker=True)
    for name, env_id in PACMAN_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="osfd_torchrl.envs.pacman.env:PacmanEnv", kwargs={"layout": name},
                         disable_env_checker=True)
    for name, env_id in DMLAB_IDS.items():
        if env_id not in gym.registry:  # the entry point imports MiniWorld (and OpenGL) only when made
            gym.register(env_id, entry_point=f"osfd_torchrl.envs.dmlab.levels:{LEVEL_CLASSES[name]}",
                         disable_env_checker=True)
