"""Pac-Man layouts: text with ``%`` wall, ``.`` food, ``o`` capsule, ``P`` Pac-Man, ``G`` ghost.

The eleven classic layout names ship as the project's own drawings in ``layouts/*.lay`` (same sizes
and ghost/food/capsule counts as the Berkeley set, different mazes). A user can pass a file path or a
layout string instead. Coordinates are (row, column) with row 0 the first line of the text.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

LAYOUT_DIR = Path(__file__).with_name("layouts")
LAYOUT_NAMES = tuple(sorted(p.stem for p in LAYOUT_DIR.glob("*.lay")))
_CHARS = set("%.oPG ")


@dataclass(frozen=True)
class Layout:
    """A parsed layout: static walls plus the initial food, capsules and agent positions."""

    name: str
    walls: np.ndarray  # bool [H, W]
    food: np.ndarray  # bool [H, W]
    capsules: np.ndarray  # bool [H, W]
    pacman: tuple[int, int]
    ghosts: tuple[tuple[int, int], ...]

    @property
    def height(self) -> int:
        return self.walls.shape[0]

    @property
    def width(self) -> int:
        return self.walls.shape[1]


def parse_layout(text: str, name: str = "<string>") -> Layout:
    """Parse layout text; errors name the line and column of what is wrong."""
    lines = [ln.rstrip("\n") for ln in text.strip("\n").split("\n")]
    if not lines or not lines[0]:
        raise ValueError(f"layout {name}: empty")
    width = len(lines[0])
    for i, ln in enumerate(lines):
        if len(ln) != width:
            raise ValueError(f"layout {name}: line {i + 1} has {len(ln)} characters, line 1 has {width} (ragged rows)")
        for j, ch in enumerate(ln):
            if ch not in _CHARS:
                raise ValueError(f"layout {name}: unknown character {ch!r} at line {i + 1}, column {j + 1}; "
                                 "expected one of '%', '.', 'o', 'P', 'G' or space")
    grid = np.array([list(ln) for ln in lines])
    pac = np.argwhere(grid == "P")
    if len(pac) != 1:
        raise ValueError(f"layout {name}: needs exactly one Pac-Man 'P', found {len(pac)}")
    walls = grid == "%"
    if not (walls[0].all() and walls[-1].all() and walls[:, 0].all() and walls[:, -1].all()):
        raise ValueError(f"layout {name}: the border must be wall ('%') all round")
    ghosts = tuple((int(r), int(c)) for r, c in np.argwhere(grid == "G"))
    for r, c in ghosts:
        if walls[r - 1, c] and walls[r + 1, c] and walls[r, c - 1] and walls[r, c + 1]:
            raise ValueError(f"layout {name}: the ghost at line {r + 1}, column {c + 1} is walled in")
    return Layout(name, walls, grid == ".", grid == "o", (int(pac[0][0]), int(pac[0][1])), ghosts)


def load_layout(layout: str) -> Layout:
    """A layout by name (``mediumClassic``), by file path, or from layout text (contains a newline)."""
    if "\n" in layout:
        return parse_layout(layout)
    if layout in LAYOUT_NAMES:
        path = LAYOUT_DIR / f"{layout}.lay"
    else:
        path = Path(layout)
        if not path.is_file():
            raise ValueError(f"unknown Pac-Man layout {layout!r}: not a layout name ({', '.join(LAYOUT_NAMES)}), "
                             "not a file, and not layout text")
    return parse_layout(path.read_text(), path.stem)
