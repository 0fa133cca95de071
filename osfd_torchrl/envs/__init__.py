"""Environments: MuJoCo maze tasks and Pac-Man, as gymnasium ids (``osfd/...``) and TorchRL envs.

``MazeEnv`` and ``BatchedMazeEnv`` import MuJoCo (the ``maze`` extra) when first used, not here.
"""

from .dmlab import LEVEL_NAMES as DMLAB_LEVELS
from .factory import make_env
from .maze.maps import MAZE_TASKS
from .pacman.env import PacmanEnv
from .pacman.layout import LAYOUT_NAMES, load_layout
from .pacman.torchrl_env import PacmanTorchEnv
from .registry import DMLAB_IDS, MAZE_IDS, PACMAN_IDS, register_envs

register_envs()

_MAZE = {"MazeEnv": ".maze.env", "BatchedMazeEnv": ".maze.batched"}


def __getattr__(name: str):
    if name in _MAZE:
        import importlib

        from ..extras import require_extra

        require_extra("maze", name)
        value = getattr(importlib.import_module(_MAZE[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["DMLAB_IDS", "DMLAB_LEVELS", "LAYOUT_NAMES", "MAZE_IDS", "MAZE_TASKS", "PACMAN_IDS", "BatchedMazeEnv",
           "MazeEnv", "PacmanEnv", "PacmanTorchEnv", "load_layout", "make_env", "register_envs"]
