"""Egocentric windows on a grid of channels: the partial observation shared by maze and Pac-Man."""

from __future__ import annotations

import numpy as np


def pad_channels(channels: np.ndarray, radius: int, wall_channel: int = 0) -> np.ndarray:
    """Pad ``[..., C, H, W]`` by ``radius`` cells on every side; outside the map reads as wall."""
    r = radius
    padded = np.pad(channels, [(0, 0)] * (channels.ndim - 2) + [(r, r), (r, r)])
    if r:
        wall = padded[..., wall_channel, :, :]
        wall[..., :r, :] = 1
        wall[..., -r:, :] = 1
        wall[..., :, :r] = 1
        wall[..., :, -r:] = 1
    return padded


def window(padded: np.ndarray, row: int, col: int, radius: int) -> np.ndarray:
    """The ``[C, 2r+1, 2r+1]`` window centred on map cell (row, col) of a map padded by ``radius``."""
    return padded[:, row: row + 2 * radius + 1, col: col + 2 * radius + 1]


def check_radius(radius: int | None, allow_full: bool = True) -> None:
    """Raise ``ValueError`` unless radius is an int in 1..4 (or None for the full map)."""
    if radius is None and allow_full:
        return
    if isinstance(radius, bool) or not isinstance(radius, (int, np.integer)) or not 1 <= radius <= 4:
        raise ValueError(f"observation radius must be an integer in 1..4{' or None (full map)' if allow_full else ''},"
                         f" got {radius!r}")
