"""Pac-Man as a gymnasium env on the reference rules (one board): ``gymnasium.make("osfd/Pacman-<layout>-v0")``.

Observation ``float32 [6, 2r+1, 2r+1]`` around Pac-Man (``radius=None``: the full board), channels
and noise model in ``observe.py``. Actions ``Discrete(5)``: North, South, East, West, Stop (an
illegal move is a Stop). Reward: the score change of the step. The episode ends on a win or a loss
and is truncated after ``max_steps``. ``info``: ``score``, ``win``, ``lose``, ``success`` (= win).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..window import check_radius
from .layout import load_layout
from .observe import check_noise, observe, render_ansi, render_rgb
from .rules import PacmanGame


class PacmanEnv(gym.Env):
    """Args: layout (name, path or text), radius (1..4 or None), noise p in [0, 1), ghost policy
    (``random`` or ``directional``), max_steps, render_mode (``rgb_array`` or ``ansi``)."""

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 10}

    def __init__(self, layout: str = "mediumClassic", *, radius: int | None = 1, noise: float = 0.0,
                 ghost_policy: str = "random", max_steps: int = 500, render_mode: str | None = None) -> None:
        check_radius(radius)
        self.noise = check_noise(noise)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.layout = load_layout(layout)
        self.radius, self.max_steps, self.render_mode = radius, int(max_steps), render_mode
        self.game = PacmanGame(self.layout, ghost_policy)
        side = None if radius is None else 2 * radius + 1
        shape = (6, self.layout.height, self.layout.width) if radius is None else (6, side, side)
        self.observation_space = spaces.Box(0.0, 1.0, shape, dtype=np.float32)
        self.action_space = spaces.Discrete(5)
        self._steps = 0

    def _arrays(self):
        g = self.game
        cells = np.array(g.ghost_cells(), dtype=np.int64).reshape(1, -1, 2)
        scared = np.array([gh.scared for gh in g.ghosts], dtype=np.int64).reshape(1, -1)
        return g.food[None], g.capsules[None], np.array([g.pacman]), cells, scared

    def _obs(self) -> np.ndarray:
        food, caps, pac, cells, scared = self._arrays()
        return observe(self.layout.walls, food, caps, pac, cells, scared, self.radius, self.noise, self.np_random)[0]

    def _info(self) -> dict[str, Any]:
        g = self.game
        return {"score": g.score, "win": g.win, "lose": g.lose, "success": g.win}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.game.reset()
        self._steps = 0
        return self._obs(), self._info()

    def step(self, action):
        if not self.action_space.contains(np.asarray(action, dtype=np.int64)):
            raise ValueError(f"action {action!r} is outside the action space {self.action_space}")
        u = self.np_random.random(len(self.game.ghosts))
        reward, over = self.game.step(int(action), u)
        self._steps += 1
        truncated = (not over) and self._steps >= self.max_steps
        return self._obs(), float(reward), bool(over), truncated, self._info()

    def render(self):
        if self.render_mode is None:
            return None
        food, caps, pac, cells, scared = self._arrays()
        from .observe import board_channels

        ch = board_channels(self.layout.walls, food, caps, pac, cells, scared)[0]
        return render_rgb(ch) if self.render_mode == "rgb_array" else render_ansi(ch)
