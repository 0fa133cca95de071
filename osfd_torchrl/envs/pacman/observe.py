"""What the Pac-Man agent sees: channel grids, the radius-r window, observation noise, and images.

Channels (``CHANNELS``): wall, food, capsule, ghost, scared ghost, Pac-Man. A ghost between two
cells is shown in the nearer one (half-cells round up).

Noise model (``noise = p``, 0 <= p < 1): every observed cell except Pac-Man's own is, independently
with probability p, replaced by a uniformly drawn content among {empty, wall, food, capsule, ghost,
scared ghost}: its first five channels are cleared and the drawn one (if any) set. The draws come
from the environment's seeded generator, so a seeded run sees the same noise again.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..window import pad_channels

CHANNELS = ("wall", "food", "capsule", "ghost", "scared_ghost", "pacman")


def check_noise(noise: float) -> float:
    if not 0.0 <= float(noise) < 1.0:
        raise ValueError(f"observation noise must lie in [0, 1), got {noise!r}")
    return float(noise)


def board_channels(walls, food, capsules, pacman, ghost_cells, scared) -> np.ndarray:
    """Full-board channels ``float32 [B, 6, H, W]`` from batched state arrays."""
    B = food.shape[0]
    H, W = walls.shape
    ch = np.zeros((B, 6, H, W), dtype=np.float32)
    ch[:, 0] = walls
    ch[:, 1] = food
    ch[:, 2] = capsules
    rows = np.arange(B)
    if ghost_cells.shape[1]:
        b = np.repeat(rows, ghost_cells.shape[1])
        gr, gc = ghost_cells[..., 0].ravel(), ghost_cells[..., 1].ravel()
        ch[b, np.where(scared.ravel() > 0, 4, 3), gr, gc] = 1.0
    ch[rows, 5, pacman[:, 0], pacman[:, 1]] = 1.0
    return ch


def local_window(channels: np.ndarray, pacman: np.ndarray, radius: int) -> np.ndarray:
    """``[B, 6, 2r+1, 2r+1]`` windows centred on Pac-Man; outside the board reads as wall."""
    padded = pad_channels(channels, radius)
    views = sliding_window_view(padded, (2 * radius + 1, 2 * radius + 1), axis=(2, 3))  # [B, 6, H, W, k, k]
    return np.ascontiguousarray(views[np.arange(len(pacman)), :, pacman[:, 0], pacman[:, 1]])


def add_noise(obs: np.ndarray, noise: float, rng: np.random.Generator, centre: tuple[int, int] | None) -> None:
    """Apply the documented noise model in place to ``obs [B, 6, h, w]``."""
    if noise <= 0.0:
        return
    B, _, h, w = obs.shape
    hit = rng.random((B, h, w)) < noise
    if centre is not None:
        hit[:, centre[0], centre[1]] = False
    content = rng.integers(0, 6, size=(B, h, w))  # 0 empty, 1 wall, 2 food, 3 capsule, 4 ghost, 5 scared
    b, i, j = np.nonzero(hit)
    obs[b, :5, i, j] = 0.0
    k = content[b, i, j]
    filled = k > 0
    obs[b[filled], k[filled] - 1, i[filled], j[filled]] = 1.0


def observe(walls, food, capsules, pacman, ghost_cells, scared, radius: int | None, noise: float,
            rng: np.random.Generator) -> np.ndarray:
    """The observation ``float32 [B, 6, k, k]`` (radius r: k = 2r+1; None: the full board)."""
    ch = board_channels(walls, food, capsules, pacman, ghost_cells, scared)
    if radius is None:
        add_noise(ch, noise, rng, None)
        if noise > 0:  # keep Pac-Man's own cell exact
            rows = np.arange(len(pacman))
            ch[rows, :5, pacman[:, 0], pacman[:, 1]] = board_channels(
                walls, food, capsules, pacman, ghost_cells, scared)[rows, :5, pacman[:, 0], pacman[:, 1]]
        return ch
    obs = local_window(ch, pacman, radius)
    add_noise(obs, noise, rng, (radius, radius))
    return obs


_COLOURS = {  # RGB per channel, drawn in this order (later wins)
    "floor": (0, 0, 0), "wall": (33, 33, 222), "food": (255, 255, 255), "capsule": (255, 184, 151),
    "ghost": (255, 0, 0), "scared_ghost": (100, 100, 255), "pacman": (255, 255, 0),
}


def render_rgb(channels: np.ndarray, cell: int = 8) -> np.ndarray:
    """``uint8 [H*cell, W*cell, 3]`` picture of one board's channels ``[6, H, W]``."""
    _, H, W = channels.shape
    img = np.zeros((H, W, cell, cell, 3), dtype=np.uint8)
    yy, xx = np.mgrid[:cell, :cell]
    d = np.hypot(yy - (cell - 1) / 2, xx - (cell - 1) / 2)
    shapes = {"wall": np.ones((cell, cell), bool), "food": d <= cell / 8 + 0.5, "capsule": d <= cell / 4 + 0.5,
              "ghost": d <= cell / 2, "scared_ghost": d <= cell / 2, "pacman": d <= cell / 2}
    for k, name in enumerate(CHANNELS):
        on = channels[k] > 0.5
        img[on[:, :, None, None] & shapes[name][None, None]] = _COLOURS[name]
    return img.transpose(0, 2, 1, 3, 4).reshape(H * cell, W * cell, 3)


def render_ansi(channels: np.ndarray) -> str:
    """Layout-style text of one board's channels ``[6, H, W]`` (ghost ``G``, scared ghost ``S``)."""
    chars = np.full(channels.shape[1:], " ")
    for k, ch in enumerate("%.o" + "GSP"):
        chars[channels[k] > 0.5] = ch
    return "\n".join("".join(row) for row in chars) + "\n"
