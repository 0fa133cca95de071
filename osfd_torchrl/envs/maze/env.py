"""Partially observable maze navigation on Gymnasium-Robotics PointMaze (real MuJoCo physics).

The ball is PointMaze's force-actuated MuJoCo body. A discrete action is a compass force held for
``frame_skip`` physics steps, run inside MuJoCo (``point_env.frame_skip``), not as Python steps.

Observation, ``float32 [C, 2r+1, 2r+1]`` (the egocentric window of radius r around the ball's cell,
outside the map padded as wall; ``radius=None`` gives the whole map instead):

- channel 0 wall, channel 1 goal (only when the goal cell is inside the window), channel 2 visited
  cells (``visited=True`` only), then in full-map mode a channel with the agent's cell;
- four constant planes: the ball's sub-cell offset (column, row; in [-0.5, 0.5]) and its velocity
  (x, y; divided by 5 m/s and clipped to [-1, 1]), so the agent is not aliased inside a cell.

Reward: +1 and the episode ends when the ball is within 0.45 of the goal (``info["success"]``);
``-1e-4`` per step otherwise; truncation after ``max_steps`` decisions.
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..window import check_radius, pad_channels, window
from .maps import DEFAULT_MAX_STEPS, MAZE_TASKS, validate_map

_S = math.sqrt(0.5)
COMPASS4 = np.array([[0, 1], [1, 0], [0, -1], [-1, 0]], dtype=np.float32)  # N E S W (world x right, y up)
COMPASS8 = np.array([[0, 1], [_S, _S], [1, 0], [_S, -_S], [0, -1], [-_S, -_S], [-1, 0], [-_S, _S]],
                    dtype=np.float32)


def compass(n_actions: int) -> np.ndarray:
    """The ``[n_actions, 2]`` unit forces of the discrete actions (4: N E S W; 8: with the diagonals)."""
    return COMPASS4 if n_actions == 4 else COMPASS8


def resolve_map(task: str | None, maze_map: list[list] | None) -> list[list]:
    """The map of ``task`` (or ``maze_map`` itself), validated; ``ValueError`` names what is wrong."""
    if maze_map is None:
        if task not in MAZE_TASKS:
            raise ValueError(f"unknown maze task {task!r}; valid tasks: {', '.join(MAZE_TASKS)}")
        maze_map = MAZE_TASKS[task]
    validate_map(maze_map, task or "maze_map")
    return maze_map


def check_options(radius: int | None, n_actions: int, frame_skip: int) -> None:
    check_radius(radius)
    if n_actions not in (4, 8):
        raise ValueError(f"n_actions must be 4 or 8, got {n_actions}")
    if int(frame_skip) != frame_skip or frame_skip < 1:
        raise ValueError(f"frame_skip must be a positive integer, got {frame_skip}")


def _forget_model_file(sim) -> None:
    """Remove the ``ant_maze<time>.xml`` that gymnasium-robotics' ``Maze.make_maze`` writes to the system
    temp dir and never removes: the model is compiled by then, nothing reads the file again."""
    try:
        os.remove(sim.tmp_xml_file_path)
    except (AttributeError, OSError):
        pass


class MazeEnv(gym.Env):
    """One maze task; see the module docstring for observation, actions and rewards.

    Args:
        task: a name of ``MAZE_TASKS`` (``u_shape``, ``s_shape``, ``spiral``, ``square_random``,
            ``room``, ``g1``, ``g2``) or None with ``maze_map`` given.
        maze_map: a custom map (rows of 1 wall / 0 free / "r" start / "g" goal / "c" either).
        radius: observation radius 1..4, or None for the full map.
        discrete: compass actions (``n_actions`` 4 or 8) for DQN/SARSA; False gives PointMaze's
            continuous 2-D force in [-1, 1] for PPO.
        frame_skip: physics steps (10 ms each) per decision.
        max_steps: decisions per episode (a per-task default when None).
        step_penalty: reward of every step that does not reach the goal.
        visited: add a channel of the cells visited this episode.
        render_mode: ``"rgb_array"`` (the top-down picture of ``render.py``, drawn without OpenGL) or
            ``"ansi"`` (text).
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        task: str | None = "u_shape",
        *,
        maze_map: list[list] | None = None,
        radius: int | None = 1,
        discrete: bool = True,
        n_actions: int = 4,
        frame_skip: int = 25,
        max_steps: int | None = None,
        step_penalty: float = -1e-4,
        visited: bool = False,
        render_mode: str | None = None,
    ) -> None:
        from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

        maze_map = resolve_map(task, maze_map)
        check_options(radius, n_actions, frame_skip)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.task, self.radius, self.discrete = task, radius, discrete
        self.max_steps = int(max_steps or DEFAULT_MAX_STEPS.get(task, 200))
        self.step_penalty = float(step_penalty)
        self.visited_channel = bool(visited)
        self.render_mode = render_mode
        # render_mode is not PointMaze's: "rgb_array" is our top-down picture (render.py), which needs no GL
        self.sim = PointMazeEnv(maze_map=[list(r) for r in maze_map], continuing_task=False, reward_type="sparse")
        _forget_model_file(self.sim)
        self.frame_skip = int(frame_skip)
        self.sim.point_env.frame_skip = self.frame_skip  # N physics steps inside MuJoCo per decision
        self.maze = self.sim.maze
        self.walls = np.array([[1.0 if c == 1 else 0.0 for c in row] for row in maze_map], dtype=np.float32)
        self.height, self.width = self.walls.shape
        self._compass = compass(n_actions)
        self.action_space = (spaces.Discrete(n_actions) if discrete
                             else spaces.Box(-1.0, 1.0, (2,), dtype=np.float32))
        n_map = 2 + int(self.visited_channel) + (1 if radius is None else 0)
        self._n_map = n_map
        side = None if radius is None else 2 * radius + 1
        shape = (n_map + 4, self.height, self.width) if radius is None else (n_map + 4, side, side)
        self.observation_space = spaces.Box(-1.0, 1.0, shape, dtype=np.float32)
        self._steps = 0
        self._visited = np.zeros_like(self.walls)
        self._xy = np.zeros(2)

    # ------------------------------------------------------------------ observation
    def _cell(self, xy: np.ndarray) -> tuple[int, int]:
        i, j = self.maze.cell_xy_to_rowcol(xy)
        return int(np.clip(i, 0, self.height - 1)), int(np.clip(j, 0, self.width - 1))

    def _observe(self, point_obs: np.ndarray) -> np.ndarray:
        xy, vel = point_obs[:2], point_obs[2:4]
        i, j = self._cell(xy)
        gi, gj = self._goal_cell
        maps = np.zeros((self._n_map, self.height, self.width), dtype=np.float32)
        maps[0] = self.walls
        maps[1, gi, gj] = 1.0
        k = 2
        if self.visited_channel:
            self._visited[i, j] = 1.0
            maps[k] = self._visited
            k += 1
        if self.radius is None:
            maps[k, i, j] = 1.0
            grid = maps
        else:
            grid = window(pad_channels(maps, self.radius), i, j, self.radius)
        cx, cy = self.maze.cell_rowcol_to_xy(np.array([i, j]))
        scale = self.maze.maze_size_scaling
        planes = np.clip([(xy[0] - cx) / scale, (cy - xy[1]) / scale, vel[0] / 5.0, vel[1] / 5.0], -1.0, 1.0)
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        obs[: self._n_map] = grid
        obs[self._n_map:] = np.asarray(planes, dtype=np.float32)[:, None, None]
        return obs

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        obs_dict, _ = self.sim.reset(seed=seed, options=options)
        self._goal_cell = self._cell(self.sim.goal)
        self._visited[:] = 0.0
        self._steps = 0
        self._xy = obs_dict["observation"][:2]
        return self._observe(obs_dict["observation"]), {"success": np.array([False])}

    def step(self, action):
        if not self.action_space.contains(np.asarray(action, dtype=self.action_space.dtype)
                                          if self.discrete else np.asarray(action, dtype=np.float32)):
            raise ValueError(f"action {action!r} is outside the action space {self.action_space}")
        force = self._compass[int(action)] if self.discrete else np.asarray(action, dtype=np.float32)
        obs_dict, _, _, _, info = self.sim.step(force)
        self._steps += 1
        success = bool(info["success"])
        reward = 1.0 if success else self.step_penalty
        truncated = (not success) and self._steps >= self.max_steps
        self._xy = obs_dict["observation"][:2]
        return self._observe(obs_dict["observation"]), reward, success, truncated, {"success": np.array([success])}

    def ball_xy(self) -> np.ndarray:
        """The ball's position (x, y) as the simulator holds it now."""
        return np.array(self.sim.point_env.data.qpos[:2])

    def top_down(self, cell: int = 32) -> np.ndarray:
        """``uint8 [H*cell, W*cell, 3]``: map, goal zone, observation window and ball (``render.top_down``)."""
        from .render import top_down

        return top_down(self.walls, self.sim.goal, self.ball_xy(), self.radius, cell=cell,
                        visited=self._visited if self.visited_channel else None)

    def render(self):
        if self.render_mode == "rgb_array":  # top-down, drawn with numpy (no OpenGL context)
            return self.top_down()
        if self.render_mode == "ansi":
            i, j = self._cell(self._xy)
            rows = []
            for r in range(self.height):
                line = ""
                for c in range(self.width):
                    line += "A" if (r, c) == (i, j) else "G" if (r, c) == self._goal_cell else \
                        "#" if self.walls[r, c] else "."
                rows.append(line)
            return "\n".join(rows) + "\n"
        return None

    def __setstate__(self, state: dict) -> None:
        # unpickling rebuilds PointMazeEnv from its constructor arguments: it writes the file anew and
        # forgets the frame skip set above
        self.__dict__.update(state)
        _forget_model_file(self.sim)
        self.sim.point_env.frame_skip = self.frame_skip

    def close(self) -> None:
        self.sim.close()
