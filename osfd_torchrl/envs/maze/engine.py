"""PointMaze physics for many boards of one map: one ``MjModel`` built in memory, N simulations of it.

The model is gymnasium-robotics' ``point.xml`` with PointMaze's wall boxes and target site added the
way ``Maze.make_maze`` adds them (cells of 1 m, walls 0.4 m high), compiled from a string: no file is
written. One decision is PointMaze's: clip the velocity to ±5, hold the force for ``frame_skip``
physics steps, run in C by ``mujoco.batch.Batch`` (MuJoCo >= 3.17; a loop of ``mj_step(m, d, nstep)``
over N ``MjData`` otherwise). ``PointEnv``'s extra ``mj_forward`` / ``mj_rnePostConstraint`` change
no state, so trajectories are bit-identical to gymnasium's (``tests/test_maze_batched.py``).

``draw_episode`` draws a start and goal with PointMaze's random calls in PointMaze's order, so a board
seeded like a ``MazeEnv`` starts the same episodes.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

SCALE = 1.0  # PointMazeEnv's maze_size_scaling (cells of 1 m) ...
HEIGHT = 0.4  # ... and maze_height
NOISE = 0.25  # PointMaze's uniform start/goal noise, in cells
GOAL_RADIUS = 0.45  # PointMaze's sparse success test
MAX_SPEED = 5.0  # PointEnv._clip_velocity

try:
    from mujoco import batch as _mj_batch
except ImportError:  # MuJoCo < 3.17: a loop over MjData
    _mj_batch = None


def point_xml_path() -> str:
    import gymnasium_robotics

    return os.path.join(os.path.dirname(gymnasium_robotics.__file__), "envs", "assets", "point", "point.xml")


def maze_xml(maze_map: list[list]) -> str:
    """The MJCF of PointMaze on ``maze_map``, as ``Maze.make_maze`` writes it to its temp file."""
    tree = ET.parse(point_xml_path())
    worldbody = tree.find(".//worldbody")
    height, width = len(maze_map), len(maze_map[0])
    s, h = SCALE, HEIGHT
    for i in range(height):
        for j in range(width):
            if maze_map[i][j] == 1:
                x = (j + 0.5) * s - width / 2 * s
                y = height / 2 * s - (i + 0.5) * s
                ET.SubElement(worldbody, "geom", name=f"block_{i}_{j}", pos=f"{x} {y} {h / 2 * s}",
                              size=f"{0.5 * s} {0.5 * s} {h / 2 * s}", type="box", material="",
                              contype="1", conaffinity="1", rgba="0.7 0.5 0.3 1.0")
    ET.SubElement(worldbody, "site", name="target", pos=f"0 0 {h / 2 * s}", size=f"{0.2 * s}",
                  rgba="1 0 0 0.7", type="sphere")
    return ET.tostring(tree.getroot(), encoding="unicode")


def maze_model(maze_map: list[list], inert_ground: bool = True) -> mujoco.MjModel:
    """The compiled model. ``inert_ground`` drops the ball's contact with the floor plane: the ball
    slides in x/y only and gravity is 0, so that contact never acts (trajectories stay bit-identical,
    checked on every map) but costs ~17 % of a decision in the solver."""
    model = mujoco.MjModel.from_xml_string(maze_xml(maze_map))
    if inert_ground:
        ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "particle_geom")
        model.geom_contype[ground] = 0
        model.geom_conaffinity[ball] = 0
    return model


def locations(maze_map: list[list]) -> tuple[np.ndarray, np.ndarray]:
    """PointMaze's goal and reset cell centres ``[k, 2]`` (x, y), in ``Maze.make_maze``'s order."""
    height, width = len(maze_map), len(maze_map[0])
    goals, resets, combined, empty = [], [], [], []
    for i in range(height):
        for j in range(width):
            c = maze_map[i][j]
            xy = np.array([(j + 0.5) * SCALE - width / 2 * SCALE, height / 2 * SCALE - (i + 0.5) * SCALE])
            if c == "r":
                resets.append(xy)
            elif c == "g":
                goals.append(xy)
            elif c == "c":
                combined.append(xy)
            elif c == 0:
                empty.append(xy)
    if not goals and not resets and not combined:
        combined = empty
    elif not resets and not combined:
        resets = empty
    elif not goals and not combined:
        goals = empty
    return np.array(goals + combined), np.array(resets + combined)


def draw_episode(rng: np.random.Generator, goals: np.ndarray, resets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(goal xy, start xy) with PointMaze's calls on its ``np_random``: goal cell, goal noise, start
    cells until one is more than half a cell from the goal, start noise."""
    goal = goals[rng.integers(low=0, high=len(goals))].copy()
    goal += [rng.uniform(low=-NOISE, high=NOISE) * SCALE, rng.uniform(low=-NOISE, high=NOISE) * SCALE]
    start = goal.copy()
    while np.linalg.norm(start - goal) <= 0.5 * SCALE:
        start = resets[rng.integers(low=0, high=len(resets))].copy()
    start += [rng.uniform(low=-NOISE, high=NOISE) * SCALE, rng.uniform(low=-NOISE, high=NOISE) * SCALE]
    return goal, start


class PointMazeBoards:
    """N balls on one maze. ``reset(ids, starts)``, ``step(forces [N, 2])``; ``qpos``/``qvel`` ``[N, 2]``.

    With ``mujoco.batch`` the arrays are live views of the batch's state rows (read, copy if kept);
    ``use_batch=False`` (or an older MuJoCo) runs a loop over N ``MjData`` instead, same results.
    """

    def __init__(self, maze_map: list[list], n: int, frame_skip: int = 25, *, inert_ground: bool = True,
                 use_batch: bool | None = None, nthread: int = 1) -> None:
        self.model = maze_model(maze_map, inert_ground)
        self.n, self.frame_skip = int(n), int(frame_skip)
        self.use_batch = _mj_batch is not None if use_batch is None else bool(use_batch)
        if self.use_batch:
            if _mj_batch is None:
                raise RuntimeError(f"mujoco {mujoco.__version__} has no mujoco.batch (new in 3.17); "
                                   "use use_batch=False")
            self._batch = _mj_batch.Batch(self.model, self.n, nthread=int(nthread))
            self.qpos, self.qvel, self._ctrl = (self._batch.bind(k) for k in ("qpos", "qvel", "ctrl"))
        else:
            self._data = [mujoco.MjData(self.model) for _ in range(self.n)]
            self.qpos = np.zeros((self.n, self.model.nq))
            self.qvel = np.zeros((self.n, self.model.nv))
        self.reset(np.ones(self.n, dtype=bool), np.zeros((self.n, 2)))

    def reset(self, mask: np.ndarray, starts: np.ndarray) -> None:
        """Boards ``mask`` (bool ``[N]``) back to MuJoCo's defaults, the ball at ``starts`` ``[k, 2]``, at rest."""
        if self.use_batch:
            self._batch.reset(mask, stage=mujoco.mjtStage.mjSTAGE_NONE)
            self.qpos[mask] = starts
            return
        for b, xy in zip(np.flatnonzero(mask), starts):
            d = self._data[b]
            mujoco.mj_resetData(self.model, d)
            d.qpos[:2] = xy
            self.qpos[b], self.qvel[b] = d.qpos, d.qvel

    def step(self, forces: np.ndarray) -> None:
        """One decision on every board: velocities clipped, ``forces [N, 2]`` held ``frame_skip`` steps."""
        if self.use_batch:
            np.minimum(np.maximum(self.qvel, -MAX_SPEED, out=self.qvel), MAX_SPEED, out=self.qvel)  # np.clip
            self._ctrl[:] = forces
            self._batch.step(nstep=self.frame_skip)
            return
        m, k = self.model, self.frame_skip
        for b, d in enumerate(self._data):
            np.clip(d.qvel, -MAX_SPEED, MAX_SPEED, out=d.qvel)
            d.ctrl[:] = forces[b]
            mujoco.mj_step(m, d, nstep=k)
            self.qpos[b], self.qvel[b] = d.qpos, d.qvel
