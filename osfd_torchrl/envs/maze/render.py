"""A top-down picture of a maze board, drawn with numpy: no OpenGL, no MuJoCo renderer.

``top_down(walls, goal_xy, ball_xy, radius)`` returns ``uint8 [H * cell, W * cell, 3]``: the map (floor,
walls), the goal's success zone (a disc of ``GOAL_RADIUS`` around the goal), the agent's observation
window (the ``2r+1`` cells around the ball's cell, outlined) and the ball at its simulated position,
drawn last. World coordinates are PointMaze's (cells of ``SCALE`` metres, the map centred on the origin,
x right, y up), so the pixel of a point ``(x, y)`` is column ``(x / SCALE + W / 2) * cell``, row
``(H / 2 - y / SCALE) * cell`` (``world_to_pixel``). ``MazeEnv.render()`` (``render_mode="rgb_array"``)
and ``BatchedMazeEnv.render(board)`` draw their boards with it.
"""

from __future__ import annotations

import numpy as np

from .engine import GOAL_RADIUS, SCALE

BALL_RADIUS = 0.2  # metres: PointMaze's particle site (the sphere itself is 0.1)
COLOURS = {
    "floor": (236, 236, 228), "visited": (205, 222, 238), "wall": (96, 78, 60), "goal": (226, 70, 60),
    "window": (240, 170, 0), "ball": (20, 80, 255),
}


def world_to_pixel(xy, height: int, width: int, cell: int) -> tuple[float, float]:
    """(row, column) in pixels, continuous, of world point ``xy`` on a map of ``height x width`` cells."""
    x, y = float(xy[0]), float(xy[1])
    return (height / 2 - y / SCALE) * cell, (x / SCALE + width / 2) * cell


def _disc(img: np.ndarray, centre: tuple[float, float], radius_px: float, colour, alpha: float = 1.0) -> None:
    """Pixels whose centre lies within ``radius_px`` of ``centre`` (row, col), blended with ``alpha``."""
    rows, cols = np.ogrid[: img.shape[0], : img.shape[1]]
    inside = (rows + 0.5 - centre[0]) ** 2 + (cols + 0.5 - centre[1]) ** 2 <= radius_px ** 2
    if alpha >= 1.0:
        img[inside] = colour
    else:
        img[inside] = (img[inside] * (1 - alpha) + np.asarray(colour) * alpha).round().astype(np.uint8)


def top_down(walls: np.ndarray, goal_xy, ball_xy, radius: int | None, *, cell: int = 32,
             visited: np.ndarray | None = None) -> np.ndarray:
    """The picture described in the module docstring.

    Args:
        walls: ``[H, W]``, 1 for a wall cell.
        goal_xy, ball_xy: world positions (x, y) of the goal and of the ball.
        radius: the observation radius (None: the agent sees the whole map, no window is drawn).
        cell: pixels per cell (>= 4).
        visited: optional ``[H, W]`` mask of the cells visited this episode (tinted).
    """
    walls = np.asarray(walls) > 0.5
    h, w = walls.shape
    if int(cell) != cell or cell < 4:
        raise ValueError(f"cell must be an integer >= 4 (pixels per maze cell), got {cell!r}")
    cell = int(cell)
    grid = np.empty((h, w, 3), dtype=np.uint8)
    grid[:] = COLOURS["floor"]
    if visited is not None:
        grid[(np.asarray(visited) > 0.5) & ~walls] = COLOURS["visited"]
    grid[walls] = COLOURS["wall"]
    img = np.repeat(np.repeat(grid, cell, axis=0), cell, axis=1)
    _disc(img, world_to_pixel(goal_xy, h, w, cell), GOAL_RADIUS / SCALE * cell, COLOURS["goal"], alpha=0.55)
    br, bc = world_to_pixel(ball_xy, h, w, cell)
    if radius is not None:  # the cells the agent observes: (2r+1)^2 around the ball's cell, clipped to the map
        i = int(np.clip(np.floor(br / cell), 0, h - 1))
        j = int(np.clip(np.floor(bc / cell), 0, w - 1))
        top, left = max(i - radius, 0) * cell, max(j - radius, 0) * cell
        bottom, right = min(i + radius + 1, h) * cell - 1, min(j + radius + 1, w) * cell - 1
        t = max(cell // 16, 1) + 1  # line width
        colour = COLOURS["window"]
        img[top: top + t, left: right + 1] = colour
        img[bottom - t + 1: bottom + 1, left: right + 1] = colour
        img[top: bottom + 1, left: left + t] = colour
        img[top: bottom + 1, right - t + 1: right + 1] = colour
    _disc(img, (br, bc), max(BALL_RADIUS / SCALE * cell, 2.0), COLOURS["ball"])
    return img
