"""The Pac-Man rules, one board, one step at a time: the reference the batched engine is tested against.

Written from the Berkeley CS188 rules (docs/design.md §3), not from their code:

- each Pac-Man move -1; food +10; the last food +500 more and a win; a capsule 0 points and every
  ghost's scared timer := 40; touching a scared ghost +200 and it returns to its start; touching a
  non-scared ghost -500 and a loss (unless the same move won);
- turn order: Pac-Man moves, eats, collision check against every ghost; then (unless the game is
  over) each ghost in turn moves, its scared timer drops by 1 (snapping to the grid when it reaches 0
  from 1), and it is checked for collision; a loss stops the remaining ghosts;
- collision when the Manhattan distance is <= 0.7; scared ghosts move at half speed, so half-cell
  positions occur; ghosts never stop and reverse only at dead ends; between cells they keep going;
- Stop is always legal for Pac-Man and an illegal move is a Stop.

Positions are kept in half-cells (integers), so the rules are exact. Ghost randomness comes in as
one uniform number per ghost per step (``ghost_u``), drawn by the caller: the same draws drive the
batched engine to identical games.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .layout import Layout

ACTION_NAMES = ("North", "South", "East", "West", "Stop")
DELTAS = ((-1, 0), (1, 0), (0, 1), (0, -1), (0, 0))  # (row, column); North is up the text
STOP = 4
REVERSE = (1, 0, 3, 2, 4)
SCARED_TIME = 40
GHOST_POLICIES = ("random", "directional")


@dataclass
class Ghost:
    pos: list[int]  # half-cells (row, column)
    start: tuple[int, int]
    direction: int = STOP
    scared: int = 0


@dataclass
class PacmanGame:
    """One board. ``reset()`` then ``step(action, ghost_u)`` -> (score change, game over)."""

    layout: Layout
    ghost_policy: str = "random"
    prob: float = 0.8  # directional ghosts: mass on the chasing (fleeing) moves
    walls: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if self.ghost_policy not in GHOST_POLICIES:
            raise ValueError(f"unknown ghost policy {self.ghost_policy!r}; expected one of {GHOST_POLICIES}")
        self.walls = self.layout.walls
        self.reset()

    def reset(self) -> None:
        lay = self.layout
        self.food = lay.food.copy()
        self.capsules = lay.capsules.copy()
        self.food_left = int(self.food.sum())
        self.pacman = list(lay.pacman)
        self.ghosts = [Ghost([2 * r, 2 * c], (2 * r, 2 * c)) for r, c in lay.ghosts]
        self.score = 0.0
        self.win = self.lose = False

    # ------------------------------------------------------------------ legality
    def legal_pacman(self) -> list[int]:
        r, c = self.pacman
        return [a for a in range(4) if not self.walls[r + DELTAS[a][0], c + DELTAS[a][1]]] + [STOP]

    def legal_ghost(self, g: Ghost) -> list[int]:
        r2, c2 = g.pos
        if r2 % 2 or c2 % 2:  # between cells: keep going
            return [g.direction]
        r, c = r2 // 2, c2 // 2
        legal = [a for a in range(4) if not self.walls[r + DELTAS[a][0], c + DELTAS[a][1]]]
        rev = REVERSE[g.direction]
        if rev in legal and len(legal) > 1:
            legal.remove(rev)
        return legal

    def ghost_probs(self, g: Ghost, legal: list[int]) -> list[float]:
        """Probability of N, S, E, W (0 for illegal moves)."""
        probs = [0.0, 0.0, 0.0, 0.0]
        if self.ghost_policy == "random":
            for a in legal:
                probs[a] = 1.0 / len(legal)
        else:
            speed = 1 if g.scared else 2
            pr, pc = 2 * self.pacman[0], 2 * self.pacman[1]
            dist = {a: abs(g.pos[0] + DELTAS[a][0] * speed - pr) + abs(g.pos[1] + DELTAS[a][1] * speed - pc)
                    for a in legal}
            best_d = max(dist.values()) if g.scared else min(dist.values())
            best = [a for a in legal if dist[a] == best_d]
            for a in best:
                probs[a] = self.prob / len(best)
            for a in legal:
                probs[a] = probs[a] + (1.0 - self.prob) / len(legal)
        total = ((probs[0] + probs[1]) + probs[2]) + probs[3]
        return [p / total for p in probs]

    @staticmethod
    def choose(probs: list[float], legal: list[int], u: float) -> int:
        cum = 0.0
        for a in range(4):
            cum = cum + probs[a]
            if u < cum and probs[a] > 0:
                return a
        return legal[-1]

    # ------------------------------------------------------------------ one step
    def _collide(self, g: Ghost) -> float:
        if g.scared:
            g.pos, g.direction, g.scared = list(g.start), STOP, 0
            return 200.0
        if not self.win:
            self.lose = True
            return -500.0
        return 0.0

    def _touching(self, g: Ghost) -> bool:
        return abs(g.pos[0] - 2 * self.pacman[0]) + abs(g.pos[1] - 2 * self.pacman[1]) <= 1  # <= 0.7 cells

    def step(self, action: int, ghost_u) -> tuple[float, bool]:
        if self.win or self.lose:
            raise RuntimeError("the game is over: reset() first")
        if action not in self.legal_pacman():
            action = STOP
        r, c = self.pacman[0] + DELTAS[action][0], self.pacman[1] + DELTAS[action][1]
        self.pacman = [r, c]
        delta = -1.0
        if self.food[r, c]:
            self.food[r, c] = False
            self.food_left -= 1
            delta += 10.0
            if self.food_left == 0:
                delta += 500.0
                self.win = True
        if self.capsules[r, c]:
            self.capsules[r, c] = False
            for g in self.ghosts:
                g.scared = SCARED_TIME
        for g in self.ghosts:
            if self._touching(g):
                delta += self._collide(g)
        if not (self.win or self.lose):
            for g, u in zip(self.ghosts, ghost_u):
                legal = self.legal_ghost(g)
                a = self.choose(self.ghost_probs(g, legal), legal, float(u))
                speed = 1 if g.scared else 2
                g.pos = [g.pos[0] + DELTAS[a][0] * speed, g.pos[1] + DELTAS[a][1] * speed]
                g.direction = a
                if g.scared == 1:  # timer runs out: snap to the grid (round half-cells up)
                    g.pos = [p + (p % 2) for p in g.pos]
                g.scared = max(0, g.scared - 1)
                if self._touching(g):
                    delta += self._collide(g)
                if self.lose:
                    break
        self.score += delta
        return delta, self.win or self.lose

    def ghost_cells(self) -> list[tuple[int, int]]:
        """Each ghost's nearest cell (half-cells round up)."""
        return [((g.pos[0] + 1) // 2, (g.pos[1] + 1) // 2) for g in self.ghosts]
