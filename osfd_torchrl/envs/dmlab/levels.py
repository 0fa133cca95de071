"""Four MiniWorld levels standing in for the paper's DeepMind Lab tasks (docs/design.md §3).

- ``nav_maze_static`` (DMLab nav_maze_static_01): a fixed 3x3-cell maze, fixed start and goal;
  +10 at the goal, and the episode ends.
- ``nav_maze_random_goal`` (nav_maze_random_goal_01): the same maze with a goal drawn per episode;
  +10 and a respawn in another cell each time it is reached, until the time budget ends (memory:
  find it once, return faster).
- ``seekavoid_arena`` (seekavoid_arena_01): an 8 m arena with 6 apples (+1) and 4 lemons (-1),
  picked up on contact; the episode ends when the apples are gone.
- ``stairway_to_melon`` (stairway_to_melon_01): a corridor with a small +1 two metres one way and a
  +20 melon nine metres the other; either ends the episode.

Observations are egocentric RGB images ``[H, W, 3]`` uint8 (64x64 or 84x84); actions are MiniWorld's
three moves: 0 turn left (15°), 1 turn right (15°), 2 forward (0.15 m). No domain randomisation, so a
seed fixes an episode. ``info["success"]``: the goal (nav levels) or the melon was reached, every apple
was collected.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces, utils

from .headless import import_miniworld

import_miniworld()
from miniworld.entity import Ball, Box  # noqa: E402
from miniworld.miniworld import MiniWorldEnv  # noqa: E402

CELL, GAP = 2.0, 0.25  # maze cell size and wall thickness (m)
# The fixed maze: a spanning tree over 3x3 cells (col, row), start (0, 0), goal (2, 2); the shortest
# path is 4 cells, with dead ends at (2, 0) and along (0, 1)-(0, 2)-(1, 2).
MAZE_EDGES = (((0, 0), (1, 0)), ((1, 0), (2, 0)), ((1, 0), (1, 1)), ((1, 1), (0, 1)), ((0, 1), (0, 2)),
              ((1, 1), (2, 1)), ((2, 1), (2, 2)), ((0, 2), (1, 2)))
MAZE_START, MAZE_GOAL = (0, 0), (2, 2)
MAZE_CELLS = tuple((i, j) for j in range(3) for i in range(3))


def cell_center(cell: tuple[int, int]) -> np.ndarray:
    i, j = cell
    return np.array([i * (CELL + GAP) + CELL / 2, 0.0, j * (CELL + GAP) + CELL / 2])


class _Level(MiniWorldEnv, utils.EzPickle):
    """Common set-up: square observations, three moves, a per-level time budget."""

    default_max_steps = 500

    def __init__(self, obs_size: int = 64, max_steps: int | None = None, render_mode: str | None = None, **kwargs):
        if obs_size not in (64, 84):
            raise ValueError(f"obs_size must be 64 or 84 (the paper's image net takes 84), got {obs_size}")
        max_steps = int(max_steps or self.default_max_steps)
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        MiniWorldEnv.__init__(self, max_episode_steps=max_steps, obs_width=obs_size, obs_height=obs_size,
                              render_mode=render_mode, window_width=256, window_height=256, **kwargs)
        utils.EzPickle.__init__(self, obs_size=obs_size, max_steps=max_steps, render_mode=render_mode, **kwargs)
        self.action_space = spaces.Discrete(self.actions.move_forward + 1)

    def step(self, action):
        obs, _, _, truncated, info = super().step(int(action))
        reward, terminated = self._event()
        if terminated:
            truncated = False
        info["success"] = np.array([self._success()])  # shape [1], as the maze env and TorchRL's reader expect
        return obs, float(reward), bool(terminated), bool(truncated), info

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        info["success"] = np.array([False])
        return obs, info

    def _event(self) -> tuple[float, bool]:
        """Reward and termination after the agent moved."""
        raise NotImplementedError

    def _success(self) -> bool:
        return False


class _FixedMaze(_Level):
    def _build_maze(self) -> None:
        rooms = {}
        for cell in MAZE_CELLS:
            x0, z0 = cell[0] * (CELL + GAP), cell[1] * (CELL + GAP)
            rooms[cell] = self.add_rect_room(min_x=x0, max_x=x0 + CELL, min_z=z0, max_z=z0 + CELL,
                                             wall_tex="brick_wall")
        for a, b in MAZE_EDGES:
            ra, rb = rooms[a], rooms[b]
            if a[0] == b[0]:  # same column: the opening spans the cell's width in x
                self.connect_rooms(ra, rb, min_x=ra.min_x, max_x=ra.max_x)
            else:
                self.connect_rooms(ra, rb, min_z=ra.min_z, max_z=ra.max_z)
        self.cell_rooms = rooms


class NavMazeStatic(_FixedMaze):
    """Fixed maze, fixed start facing +x, fixed goal: +10 on reaching it, and the episode ends."""

    default_max_steps = 400

    def _gen_world(self):
        self._build_maze()
        self.goal = self.place_entity(Box(color="red", size=0.6), pos=cell_center(MAZE_GOAL), dir=0.0)
        self.place_agent(pos=cell_center(MAZE_START), dir=0.0)
        self.reached = False

    def _event(self):
        if self.near(self.goal):
            self.reached = True
            return 10.0, True
        return 0.0, False

    def _success(self):
        return self.reached


class NavMazeRandomGoal(_FixedMaze):
    """The same maze; a goal cell per episode, +10 and a respawn in another cell each time it is reached."""

    default_max_steps = 600

    def _gen_world(self):
        self._build_maze()
        self.goal_cell = MAZE_CELLS[self.np_random.integers(len(MAZE_CELLS))]
        self.goal = self.place_entity(Box(color="red", size=0.6), pos=cell_center(self.goal_cell), dir=0.0)
        self._respawn()
        self.goals_reached = 0

    def _respawn(self) -> None:
        others = [c for c in MAZE_CELLS if c != self.goal_cell]
        cell = others[self.np_random.integers(len(others))]
        self.place_agent(room=self.cell_rooms[cell])

    def _event(self):
        if self.near(self.goal):
            self.goals_reached += 1
            self.entities.remove(self.agent)  # place_agent appends the agent again
            self._respawn()
            return 10.0, False
        return 0.0, False

    def _success(self):
        return self.goals_reached > 0

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        info["goals_reached"] = self.goals_reached
        if reward:  # the respawn moved the agent: show the new view
            obs = self.render_obs()
        return obs, reward, terminated, truncated, info


class SeekAvoidArena(_Level):
    """An 8 m arena: 6 apples (+1) and 4 lemons (-1), collected on contact; ends when no apple is left."""

    default_max_steps = 400
    n_apples, n_lemons = 6, 4

    def _gen_world(self):
        self.add_rect_room(min_x=0, max_x=8, min_z=0, max_z=8, wall_tex="concrete", floor_tex="asphalt")
        self.pickups = [(self.place_entity(Ball(color="green", size=0.5)), 1.0) for _ in range(self.n_apples)]
        self.pickups += [(self.place_entity(Ball(color="yellow", size=0.5)), -1.0) for _ in range(self.n_lemons)]
        self.place_agent()

    def _event(self):
        reward = 0.0
        for item in list(self.pickups):
            ent, value = item
            if self.near(ent):
                reward += value
                self.entities.remove(ent)
                self.pickups.remove(item)
        return reward, not any(v > 0 for _, v in self.pickups)

    def _success(self):
        return not any(v > 0 for _, v in self.pickups)


class StairwayToMelon(_Level):
    """A 14 m corridor; the agent starts at x = 4 facing along it either way: +1 at x = 2, +20 at x = 13."""

    default_max_steps = 300
    start_x, near_x, far_x = 4.0, 2.0, 13.0

    def _gen_world(self):
        self.add_rect_room(min_x=0, max_x=14, min_z=0, max_z=2, wall_tex="wood", floor_tex="floor_tiles_bw")
        self.small = self.place_entity(Box(color="blue", size=0.5), pos=np.array([self.near_x, 0.0, 1.0]), dir=0.0)
        self.melon = self.place_entity(Ball(color="green", size=0.7), pos=np.array([self.far_x, 0.0, 1.0]), dir=0.0)
        facing = 0.0 if self.np_random.random() < 0.5 else math.pi
        self.place_agent(pos=np.array([self.start_x, 0.0, 1.0]), dir=facing)
        self.got_melon = False

    def _event(self):
        if self.near(self.melon):
            self.got_melon = True
            return 20.0, True
        if self.near(self.small):
            return 1.0, True
        return 0.0, False

    def _success(self):
        return self.got_melon
