"""N PointMaze boards of one task as one native TorchRL env: ``batch_size=[N]``, partial resets.

Same observations, actions, rewards, ``success``, termination and truncation as N ``MazeEnv``s
through ``GymWrapper`` (what ``make_env`` built per board before), checked step for step in
``tests/test_maze_batched.py``; the physics runs for all boards in C (``engine.PointMazeBoards``), the
windows are built for all boards with numpy (``MazeBoards``). This is the fast path the training code
uses for ``num_envs > 1``; ``MazeEnv`` on gymnasium-robotics stays the reference and the one-env path.

The env also writes what ``make_env``'s ``InitTracker``, ``StepCounter`` and ``RewardSum`` would add
(``is_init``, ``step_count``, ``episode_reward``), so it needs no transform per step.

Seeds: board i draws its episodes from ``np_random(seed + i)`` (or ``seed[i]`` for a list of N seeds)
with PointMaze's calls. ``set_seed`` also draws each board's first episode, as ``GymWrapper.set_seed``
(a reset with the seed) does, so board i plays exactly the episodes of
``make_env(f"maze:{task}", seed=seed + i)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from gymnasium.utils import seeding
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase

from ..actions import not_one_hot
from ..native import counter_specs, done_spec, flag_spec
from ..window import pad_channels
from .engine import GOAL_RADIUS, SCALE, PointMazeBoards, draw_episode, locations
from .env import check_options, compass, resolve_map
from .maps import DEFAULT_MAX_STEPS


def board_seeds(seed, n: int) -> list[int | None]:
    """One seed per board: ``seed + i`` for an int, the list itself for a list of n, all None for None."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (Sequence, np.ndarray, torch.Tensor)) and not isinstance(seed, str):
        seeds = list(seed.tolist() if hasattr(seed, "tolist") else seed)
        if len(seeds) != n:
            raise ValueError(f"seed: expected one int or a list of {n} seeds (one per board), "
                             f"got a list of {len(seeds)}")
        for s in seeds:
            if not (s is None or (isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0)):
                raise ValueError(f"seed: every seed of the list must be a non-negative integer or None, got {s!r}")
        return [None if s is None else int(s) for s in seeds]
    raise ValueError(f"seed must be None, a non-negative integer or a list of {n} of them, got {seed!r}")


def goal_distance(xy: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Row-wise ``np.linalg.norm(xy - goal)``, PointMaze's success distance, with its bits: the norm of one
    2-vector is ``sqrt(d.dot(d))``, which a row-wise matmul reproduces (``sqrt(x*x + y*y)`` differs in the
    last bit for ~8 % of vectors, which could flip a success exactly at the radius)."""
    d = (xy - goal)[:, None, :]
    return np.sqrt(np.matmul(d, d.transpose(0, 2, 1))[:, 0, 0])


class MazeBoards:
    """The numpy side: N boards' episodes, counters and ``MazeEnv`` observations over ``PointMazeBoards``.

    ``seed(seeds)``, ``reset(mask)``, ``step(forces [N, 2])`` -> (success, truncated, reward); after each,
    ``obs`` is a new ``[N, C, h, w]`` array (never written in place afterwards), ``steps`` and ``returns``
    the counters of ``StepCounter`` and ``RewardSum``.
    """

    def __init__(self, maze_map: list[list], n: int, *, radius: int | None, visited: bool, frame_skip: int,
                 max_steps: int, step_penalty: float, **engine_options) -> None:
        self.n, self.radius, self.max_steps = n, radius, max_steps
        self.penalty = np.float32(step_penalty)
        self.engine = PointMazeBoards(maze_map, n, frame_skip, **engine_options)
        walls = np.array([[1.0 if c == 1 else 0.0 for c in row] for row in maze_map], dtype=np.float32)
        self.height, self.width = h, w = walls.shape
        self.goals, self.starts = locations(maze_map)
        self.visited = bool(visited)
        self.n_map = 2 + int(self.visited) + (1 if radius is None else 0)
        # every board's map channels (wall, goal, visited), padded by r (outside: wall) as MazeEnv pads them
        r = radius or 0
        self.maps = np.zeros((n, self.n_map, h + 2 * r, w + 2 * r), dtype=np.float32)
        self.maps[:, 0] = pad_channels(walls[None], r)[0] if r else walls
        if radius is None:
            self.shape = (self.n_map + 4, h, w)
        else:
            side = 2 * r + 1
            self.shape = (self.n_map + 4, side, side)
            # offsets into one board's flattened maps of the window around each cell: [h, w, n_map*side*side]
            span = np.arange(side)
            ch, rr, cc = np.meshgrid(np.arange(self.n_map), span, span, indexing="ij")
            base = (ch * (h + 2 * r) + rr) * (w + 2 * r) + cc
            self.window_at = (np.arange(h)[:, None, None] * (w + 2 * r) + np.arange(w)[None, :, None]
                              + base.reshape(1, 1, -1))
        self.centre_x = (np.arange(w) + 0.5) * SCALE - w / 2 * SCALE  # Maze.cell_rowcol_to_xy
        self.centre_y = h / 2 * SCALE - (np.arange(h) + 0.5) * SCALE
        self.goal_xy = np.zeros((n, 2))
        self.goal_cell = np.zeros((n, 2), dtype=np.int64)
        self.steps = np.zeros((n, 1), dtype=np.int64)
        self.returns = np.zeros((n, 1), dtype=np.float32)
        self.obs = np.zeros((n, *self.shape), dtype=np.float32)
        self.rows = np.arange(n)
        self.rngs: list[np.random.Generator] = []

    def seed(self, seeds: list[int | None]) -> None:
        self.rngs = [seeding.np_random(s)[0] for s in seeds]

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``MazeEnv._cell``: (row, col) of the cell holding each xy, clipped into the map."""
        i = np.floor((self.height / 2 * SCALE - xy[:, 1]) / SCALE).astype(np.int64)
        j = np.floor((xy[:, 0] + self.width / 2 * SCALE) / SCALE).astype(np.int64)
        return np.minimum(np.maximum(i, 0), self.height - 1), np.minimum(np.maximum(j, 0), self.width - 1)

    def observe(self, rows: np.ndarray) -> np.ndarray:
        """``MazeEnv._observe`` for boards ``rows`` (int ``[k]``), marking their cells visited."""
        xy, vel = self.engine.qpos[rows, :2], self.engine.qvel[rows, :2]
        i, j = self.cells(xy)
        r, nm, k = self.radius, self.n_map, len(rows)
        obs = np.empty((k, *self.shape), dtype=np.float32)
        if r is None:
            if self.visited:
                self.maps[rows, 2, i, j] = 1.0
            obs[:, :nm] = self.maps[rows]  # its last channel (the agent's cell) stays 0 in maps
            obs[np.arange(k), nm - 1, i, j] = 1.0
        else:
            if self.visited:
                self.maps[rows, 2, i + r, j + r] = 1.0
            flat = self.maps.reshape(self.n, -1)
            obs[:, :nm] = flat[rows[:, None], self.window_at[i, j]].reshape(k, nm, *self.shape[1:])
        planes = np.empty((k, 4))
        planes[:, 0] = (xy[:, 0] - self.centre_x[j]) / SCALE
        planes[:, 1] = (self.centre_y[i] - xy[:, 1]) / SCALE
        planes[:, 2:] = vel / 5.0
        obs[:, nm:] = np.minimum(np.maximum(planes, -1.0), 1.0).astype(np.float32)[:, :, None, None]
        return obs

    def reset(self, mask: np.ndarray) -> None:
        rows = np.flatnonzero(mask)
        if not len(rows):
            return
        starts = np.empty((len(rows), 2))
        for n, b in enumerate(rows):
            self.goal_xy[b], starts[n] = draw_episode(self.rngs[b], self.goals, self.starts)
        self.engine.reset(mask, starts)
        gi, gj = self.cells(self.goal_xy[rows])
        self.goal_cell[rows, 0], self.goal_cell[rows, 1] = gi, gj
        self.maps[rows, 1:] = 0.0
        self.maps[rows, 1, gi + (self.radius or 0), gj + (self.radius or 0)] = 1.0
        self.steps[rows] = 0
        self.returns[rows] = 0.0
        obs = self.obs.copy()  # a copy: the last step's observation tensor shares self.obs's memory
        obs[rows] = self.observe(rows)
        self.obs = obs

    def step(self, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One decision on every board -> (success, truncated, reward), each ``[N, 1]``."""
        self.engine.step(forces)
        success = goal_distance(self.engine.qpos[:, :2], self.goal_xy)[:, None] <= GOAL_RADIUS
        self.steps += 1
        truncated = ~success & (self.steps >= self.max_steps)
        reward = np.where(success, np.float32(1.0), self.penalty)
        self.returns += reward
        self.obs = self.observe(self.rows)
        return success, truncated, reward


class BatchedMazeEnv(EnvBase):
    """``num_envs`` boards of one maze task; options as ``MazeEnv``'s (see ``envs/maze/env.py``).

    Args:
        task, maze_map, radius, discrete, n_actions, frame_skip, max_steps, step_penalty, visited:
            as ``MazeEnv``.
        num_envs: the number of boards N (>= 1).
        seed: an int (board i from ``seed + i``), a list of N seeds, or None (fresh entropy).
        inert_ground: drop the ball's never-acting floor contact (faster, same trajectories).
        use_batch: ``mujoco.batch.Batch`` (default where MuJoCo has it) or a loop over N ``MjData``.
        nthread: the Batch's threads (1: the calling thread only).

    Keys: ``observation``, ``success``, ``is_init``, ``step_count``, ``episode_reward``; actions are
    one-hot ``[N, n_actions]`` (int64, as ``GymWrapper`` gives a ``MazeEnv``) or forces ``[N, 2]`` in
    [-1, 1] with ``discrete=False``. ``boards`` is the numpy side, ``boards.engine`` the physics.
    """

    batch_locked = True

    def __init__(self, task: str | None = "u_shape", *, num_envs: int = 1, maze_map: list[list] | None = None,
                 radius: int | None = 1, discrete: bool = True, n_actions: int = 4, frame_skip: int = 25,
                 max_steps: int | None = None, step_penalty: float = -1e-4, visited: bool = False,
                 seed=None, inert_ground: bool = True, use_batch: bool | None = None, nthread: int = 1,
                 device: str = "cpu") -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer (the number of boards), got {num_envs!r}")
        n = int(num_envs)
        maze_map = resolve_map(task, maze_map)
        check_options(radius, n_actions, frame_skip)
        board_seeds(seed, n)  # a bad seed fails before the model is built
        super().__init__(device=device, batch_size=torch.Size([n]))
        self.task, self.radius, self.discrete, self.n_actions = task, radius, bool(discrete), int(n_actions)
        self.max_steps = int(max_steps or DEFAULT_MAX_STEPS.get(task, 200))
        self.boards = MazeBoards(maze_map, n, radius=radius, visited=visited, frame_skip=int(frame_skip),
                                 max_steps=self.max_steps, step_penalty=float(step_penalty),
                                 inert_ground=inert_ground, use_batch=use_batch, nthread=nthread)
        self._compass = compass(self.n_actions)
        self._one_hot = np.eye(self.n_actions, dtype=np.int64)
        self._cpu = self.device is None or self.device.type == "cpu"
        self._make_specs()
        self._set_seed(seed)

    def _make_specs(self) -> None:
        B, dev = self.batch_size, self.device
        self.observation_spec = Composite(
            observation=Bounded(-1.0, 1.0, (*B, *self.boards.shape), dtype=torch.float32, device=dev),
            success=flag_spec(B, dev), **counter_specs(B, dev), shape=B, device=dev,
        )
        if self.discrete:
            self.action_spec = OneHot(self.n_actions, (*B, self.n_actions), dtype=torch.int64, device=dev)
        else:
            self.action_spec = Bounded(-1.0, 1.0, (*B, 2), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded((*B, 1), dtype=torch.float32, device=dev)
        self.done_spec = done_spec(B, dev)

    # ------------------------------------------------------------------ seeds
    def set_seed(self, seed=None, static_seed: bool = False):
        """Seed board i with ``seed + i`` (or ``seed[i]``) and draw its next episode; returns the next
        free seed (``seed + N``) for an int, else None."""
        self._set_seed(seed)
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return int(seed) if static_seed else int(seed) + self.batch_size[0]
        return None

    def _set_seed(self, seed) -> None:
        self.boards.seed(board_seeds(seed, self.batch_size[0]))
        self.boards.reset(np.ones(self.batch_size[0], dtype=bool))  # as GymWrapper.set_seed's reset

    # ------------------------------------------------------------------ TorchRL API
    def _tensor(self, a: np.ndarray) -> torch.Tensor:
        t = torch.from_numpy(a)
        return t if self._cpu else t.to(self.device)

    def _out(self, success: np.ndarray, truncated: np.ndarray, init: bool, **extra) -> TensorDict:
        b, t = self.boards, self._tensor
        return TensorDict({
            "observation": t(b.obs), "step_count": t(b.steps.copy()), "episode_reward": t(b.returns.copy()),
            "success": t(success), "done": t(success | truncated), "terminated": t(success.copy()),
            "truncated": t(truncated), "is_init": t(np.full(success.shape, init)), **extra,
        }, self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        else:
            mask = np.ones(n, dtype=bool)
        self.boards.reset(mask)
        no = np.zeros((n, 1), dtype=bool)
        return self._out(no, no.copy(), True)

    def _forces(self, action: torch.Tensor) -> np.ndarray:
        n = self.batch_size[0]
        a = action.detach().cpu().numpy()
        if self.discrete:
            if a.shape == (n, self.n_actions):
                idx = a.argmax(-1)
                if np.array_equal(a, self._one_hot[idx]):
                    return self._compass[idx]
            bad = not_one_hot(a) if a.shape == (n, self.n_actions) else ""
            raise ValueError(f"action must be one-hot over {self.n_actions} compass moves with shape "
                             f"({n}, {self.n_actions}) (one row per board), got shape {tuple(a.shape)}{bad}")
        if a.shape != (n, 2) or not (np.isfinite(a).all() and (np.abs(a) <= 1.0).all()):
            raise ValueError(f"action must be forces in [-1, 1] with shape ({n}, 2) (one row per board), "
                             f"got shape {tuple(a.shape)}"
                             + ("" if a.shape != (n, 2) else " with values outside [-1, 1] or not finite"))
        return a.astype(np.float32)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        success, truncated, reward = self.boards.step(self._forces(tensordict.get("action")))
        return self._out(success, truncated, False, reward=self._tensor(reward))

    def render(self, board: int = 0, cell: int = 32) -> np.ndarray:
        """Board ``board`` from above, ``uint8 [H*cell, W*cell, 3]`` (``render.top_down``: no OpenGL)."""
        from .render import top_down

        n = self.batch_size[0]
        if isinstance(board, bool) or not isinstance(board, (int, np.integer)) or not 0 <= board < n:
            raise ValueError(f"board must be an integer in 0..{n - 1}, got {board!r}")
        b = self.boards
        visited = b.maps[board, 2] if b.visited else None
        if visited is not None and b.radius:
            visited = visited[b.radius: -b.radius, b.radius: -b.radius]
        walls = b.maps[board, 0][b.radius: -b.radius, b.radius: -b.radius] if b.radius else b.maps[board, 0]
        return top_down(walls, b.goal_xy[board], b.engine.qpos[board, :2], b.radius, cell=cell, visited=visited)

    def _assert_tensordict_shape(self, tensordict: TensorDictBase) -> None:
        if tensordict.batch_size != self.batch_size:
            raise RuntimeError(f"{type(self).__name__}: expected a tensordict with batch_size "
                               f"{list(self.batch_size)} (one row per board), got {list(tensordict.batch_size)}")
