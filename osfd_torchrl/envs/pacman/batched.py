"""The Pac-Man rules of ``rules.py`` on a batch of boards at once (numpy), for speed.

Same state, same turn order, same arithmetic (half-cell integers; ghost probabilities summed in the
same order), so with the same actions and ghost draws it plays the same games as ``PacmanGame``;
``tests/test_pacman.py`` checks that step for step. Boards whose game is over are left untouched
until ``reset(mask)``.
"""

from __future__ import annotations

import numpy as np

from .layout import Layout
from .rules import DELTAS, GHOST_POLICIES, REVERSE, SCARED_TIME, STOP

_D = np.array(DELTAS, dtype=np.int64)  # [5, 2]
_REV = np.array(REVERSE, dtype=np.int64)


class BatchedPacman:
    """``B`` boards of one layout. ``reset(mask)``, ``step(actions [B], ghost_u [B, G])`` -> (delta, over)."""

    def __init__(self, layout: Layout, batch: int, ghost_policy: str = "random", prob: float = 0.8) -> None:
        if ghost_policy not in GHOST_POLICIES:
            raise ValueError(f"unknown ghost policy {ghost_policy!r}; expected one of {GHOST_POLICIES}")
        self.layout, self.B, self.ghost_policy, self.prob = layout, int(batch), ghost_policy, float(prob)
        self.walls = layout.walls
        self.G = len(layout.ghosts)
        self.gstart = 2 * np.array(layout.ghosts, dtype=np.int64).reshape(self.G, 2)
        B, G = self.B, self.G
        self.food = np.zeros((B, *self.walls.shape), dtype=bool)
        self.capsules = np.zeros_like(self.food)
        self.food_left = np.zeros(B, dtype=np.int64)
        self.pacman = np.zeros((B, 2), dtype=np.int64)
        self.gpos = np.zeros((B, G, 2), dtype=np.int64)
        self.gdir = np.full((B, G), STOP, dtype=np.int64)
        self.gscared = np.zeros((B, G), dtype=np.int64)
        self.score = np.zeros(B)
        self.win = np.zeros(B, dtype=bool)
        self.lose = np.zeros(B, dtype=bool)
        self._rows = np.arange(B)
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        m = np.ones(self.B, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        lay = self.layout
        self.food[m] = lay.food
        self.capsules[m] = lay.capsules
        self.food_left[m] = int(lay.food.sum())
        self.pacman[m] = lay.pacman
        self.gpos[m] = self.gstart
        self.gdir[m] = STOP
        self.gscared[m] = 0
        self.score[m] = 0.0
        self.win[m] = False
        self.lose[m] = False

    def _walls_at(self, rc: np.ndarray) -> np.ndarray:
        return self.walls[rc[..., 0], rc[..., 1]]

    def _collide(self, g: int, touch: np.ndarray, delta: np.ndarray) -> None:
        eaten = touch & (self.gscared[:, g] > 0)
        delta += 200.0 * eaten
        self.gpos[eaten, g] = self.gstart[g]
        self.gdir[eaten, g] = STOP
        self.gscared[eaten, g] = 0
        killed = touch & ~eaten & ~self.win
        delta -= 500.0 * killed
        self.lose |= killed

    def _touching(self, g: int) -> np.ndarray:
        return np.abs(self.gpos[:, g] - 2 * self.pacman).sum(-1) <= 1

    def _ghost_probs(self, g: int, legal: np.ndarray) -> np.ndarray:
        n_legal = legal.sum(-1, keepdims=True)
        if self.ghost_policy == "random":
            probs = legal / n_legal
        else:
            scared = self.gscared[:, g] > 0
            speed = np.where(scared, 1, 2)[:, None, None]
            newpos = self.gpos[:, g, None, :] + _D[None, :4] * speed  # [B, 4, 2]
            dist = np.abs(newpos - 2 * self.pacman[:, None, :]).sum(-1)  # [B, 4]
            big = np.iinfo(np.int64).max
            best_min = np.where(legal, dist, big).min(-1, keepdims=True)
            best_max = np.where(legal, dist, -1).max(-1, keepdims=True)
            best_d = np.where(scared[:, None], best_max, best_min)
            best = legal & (dist == best_d)
            probs = np.where(best, self.prob / best.sum(-1, keepdims=True), 0.0)
            probs = np.where(legal, probs + (1.0 - self.prob) / n_legal, probs)
        total = ((probs[:, 0] + probs[:, 1]) + probs[:, 2]) + probs[:, 3]
        return probs / total[:, None]

    def _ghost_legal(self, g: int) -> np.ndarray:
        pos = self.gpos[:, g]
        between = (pos % 2).any(-1)
        cell = pos // 2
        legal = ~self.walls[cell[:, None, 0] + _D[None, :4, 0], cell[:, None, 1] + _D[None, :4, 1]]  # [B, 4]
        rev = _REV[self.gdir[:, g]]
        has_rev = (rev < 4) & legal[self._rows, np.minimum(rev, 3)]
        drop = has_rev & (legal.sum(-1) > 1)
        legal[self._rows[drop], rev[drop]] = False
        keep = np.zeros_like(legal)
        keep[self._rows, np.minimum(self.gdir[:, g], 3)] = True
        return np.where(between[:, None], keep, legal)

    def step(self, actions: np.ndarray, ghost_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance every board that is still playing; returns (score change [B], game over [B])."""
        active = ~(self.win | self.lose)
        act = np.asarray(actions, dtype=np.int64)
        target = self.pacman + _D[act]
        act = np.where(self._walls_at(target), STOP, act)
        self.pacman = np.where(active[:, None], self.pacman + _D[act], self.pacman)
        delta = np.where(active, -1.0, 0.0)
        r, c = self.pacman[:, 0], self.pacman[:, 1]
        ate = active & self.food[self._rows, r, c]
        self.food[self._rows[ate], r[ate], c[ate]] = False
        self.food_left -= ate
        delta += 10.0 * ate
        won = ate & (self.food_left == 0)
        delta += 500.0 * won
        self.win |= won
        cap = active & self.capsules[self._rows, r, c]
        self.capsules[self._rows[cap], r[cap], c[cap]] = False
        self.gscared[cap] = SCARED_TIME
        for g in range(self.G):
            self._collide(g, active & self._touching(g), delta)
        moving = active & ~self.win & ~self.lose
        for g in range(self.G):
            if not moving.any():
                break
            legal = self._ghost_legal(g)
            probs = self._ghost_probs(g, legal)
            cum = probs.copy()
            cum[:, 1] = cum[:, 0] + probs[:, 1]
            cum[:, 2] = cum[:, 1] + probs[:, 2]
            cum[:, 3] = cum[:, 2] + probs[:, 3]
            hit = (ghost_u[:, g, None] < cum) & (probs > 0)
            last_legal = 3 - np.argmax(legal[:, ::-1], axis=-1)
            choice = np.where(hit.any(-1), np.argmax(hit, axis=-1), last_legal)
            speed = np.where(self.gscared[:, g] > 0, 1, 2)
            new = self.gpos[:, g] + _D[choice] * speed[:, None]
            snap = self.gscared[:, g] == 1
            new = np.where(snap[:, None], new + (new % 2), new)
            self.gpos[:, g] = np.where(moving[:, None], new, self.gpos[:, g])
            self.gdir[:, g] = np.where(moving, choice, self.gdir[:, g])
            self.gscared[:, g] = np.where(moving, np.maximum(0, self.gscared[:, g] - 1), self.gscared[:, g])
            self._collide(g, moving & self._touching(g), delta)
            moving &= ~self.lose
        self.score += delta
        return delta, self.win | self.lose

    def ghost_cells(self) -> np.ndarray:
        """``[B, G, 2]`` nearest cells (half-cells round up)."""
        return (self.gpos + 1) // 2
