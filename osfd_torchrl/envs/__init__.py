"""Environments: MuJoCo maze tasks and Pac-Man, as gymnasium ids (``osfd/...``) and TorchRL envs."""

from .dmlab import LEVEL_NAMES as DMLAB_LEVELS
from .factory import make_env
from .maze.batched import BatchedMazeEnv
from .maze.env import MazeEnv
from .maze.maps import MAZE_TASKS
from .pacman.env import PacmanEnv
from .pacman.layout import LAYOUT_NAMES, load_layout
from .pacman.torchrl_env import PacmanTorchEnv
from .registry import DMLAB_IDS, MAZE_IDS, PACMAN_IDS, register_envs

register_envs()

__all__ = ["DMLAB_IDS", "DMLAB_LEVELS", "LAYOUT_NAMES", "MAZE_IDS", "MAZE_TASKS", "PACMAN_IDS", "BatchedMazeEnv",
           "MazeEnv", "PacmanEnv", "PacmanTorchEnv", "load_layout", "make_env", "register_envs"]
