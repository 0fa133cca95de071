"""The seven maze tasks (docs/design.md §3): our own maps, each with a BFS-checked path from start to goal.

Cells: 1 wall, 0 free, "r" start, "g" goal (PointMaze's convention). A map without "r"/"g" cells
(square-random) draws start and goal anew each episode among the free cells.
"""

from __future__ import annotations

from collections import deque

R, G = "r", "g"

U_SHAPE = [
    [1, 1, 1, 1, 1],
    [1, R, 0, 0, 1],
    [1, 1, 1, 0, 1],
    [1, G, 0, 0, 1],
    [1, 1, 1, 1, 1],
]

S_SHAPE = [
    [1, 1, 1, 1, 1, 1, 1],
    [1, R, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 0, 0, 0, 0, G, 1],
    [1, 1, 1, 1, 1, 1, 1],
]

ROOM = [
    [1, 1, 1, 1, 1, 1, 1, 1, 1],
    [1, 0, 0, 0, 1, 0, 0, G, 1],
    [1, 0, 0, 0, 0, 0, 0, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 0, 1, 1, 1, 0, 1, 1],
    [1, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 0, 0, 0, 0, 0, 0, 1],
    [1, R, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1],
]

SPIRAL = [
    [1, 1, 1, 1, 1, 1, 1, 1, 1],
    [1, R, 0, 0, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 1, 0, 1],
    [1, 0, 1, 1, 1, 0, 1, 0, 1],
    [1, 0, 1, G, 1, 0, 1, 0, 1],
    [1, 0, 1, 0, 0, 0, 1, 0, 1],
    [1, 0, 1, 1, 1, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1],
]

SQUARE_RANDOM = [[1] * 7] + [[1, 0, 0, 0, 0, 0, 1] for _ in range(5)] + [[1] * 7]

_MEDIUM = [
    [1, 1, 1, 1, 1, 1, 1, 1],
    [1, R, 0, 1, 1, 0, 0, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 0, 0, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 0, 0, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1],
]


def _with_goal(base: list[list], row: int, col: int) -> list[list]:
    out = [list(r) for r in base]
    out[row][col] = G
    return out


G1 = _with_goal(_MEDIUM, 2, 6)
G2 = _with_goal(_MEDIUM, 6, 6)

MAZE_TASKS: dict[str, list[list]] = {
    "u_shape": U_SHAPE,
    "s_shape": S_SHAPE,
    "spiral": SPIRAL,
    "square_random": SQUARE_RANDOM,
    "room": ROOM,
    "g1": G1,
    "g2": G2,
}

# decisions per episode before truncation (about 6-10x the shortest path in cells)
DEFAULT_MAX_STEPS = {"u_shape": 100, "s_shape": 200, "spiral": 300, "square_random": 100, "room": 200,
                     "g1": 150, "g2": 150}


def cells(maze_map: list[list], kind) -> list[tuple[int, int]]:
    return [(i, j) for i, row in enumerate(maze_map) for j, c in enumerate(row) if c == kind]


def free(maze_map: list[list], i: int, j: int) -> bool:
    return 0 <= i < len(maze_map) and 0 <= j < len(maze_map[i]) and maze_map[i][j] != 1


def shortest_path(maze_map: list[list], start: tuple[int, int], goal: tuple[int, int]) -> int | None:
    """Length in cell moves of the shortest 4-connected path, or None if the goal is unreachable."""
    seen, queue = {start: 0}, deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            return seen[cell]
        i, j = cell
        for nxt in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if nxt not in seen and free(maze_map, *nxt):
                seen[nxt] = seen[cell] + 1
                queue.append(nxt)
    return None


def validate_map(maze_map: list[list], name: str = "maze_map") -> None:
    """Rectangular, walled, only 0/1/r/g/c cells, and every start reaches every goal."""
    if not maze_map or not all(isinstance(r, (list, tuple)) for r in maze_map):
        raise ValueError(f"{name}: expected a list of rows")
    width = len(maze_map[0])
    for i, row in enumerate(maze_map):
        if len(row) != width:
            raise ValueError(f"{name}: row {i} has {len(row)} cells, row 0 has {width}")
        for j, c in enumerate(row):
            if c not in (0, 1, R, G, "c"):
                raise ValueError(f"{name}: unknown cell {c!r} at row {i}, column {j}; expected 0, 1, 'r', 'g', 'c'")
    starts = cells(maze_map, R) + cells(maze_map, "c") or cells(maze_map, 0)
    goals = cells(maze_map, G) + cells(maze_map, "c") or cells(maze_map, 0)
    if not starts or not goals:
        raise ValueError(f"{name}: no free cell")
    for s in starts:
        for g in goals:
            if s != g and shortest_path(maze_map, s, g) is None:
                raise ValueError(f"{name}: goal {g} is unreachable from start {s}")
