"""What each ``env.kind`` of the training config is: one record per kind, read by the config check
(``training/validate.py``), the builder (``training/builders.py``) and ``make_env`` alike.

A kind names the config key that picks the env (``task``, ``layout``, ``level``, ``id``), how that becomes
``make_env``'s name (``maze:<task>``), the options passed on to ``make_env`` with the values each may take,
and the extra its envs need (``extras.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .dmlab import LEVEL_NAMES
from .maze.maps import MAZE_TASKS
from .pacman.layout import LAYOUT_NAMES
from .pacman.rules import GHOST_POLICIES


@dataclass(frozen=True)
class Option:
    """One ``env.<key>`` value and the range it may take: ``integer`` (``lo``..``hi``), ``number``
    (``[lo, hi)`` with ``hi_open``), ``choice`` (one of ``choices``) or ``flag``; ``null``: None allowed
    (what None means is the env's: the full map, its own step budget)."""

    key: str
    type: str
    lo: float | None = None
    hi: float | None = None
    hi_open: bool = False
    choices: tuple = ()
    null: bool = False


@dataclass(frozen=True)
class EnvKind:
    name: str
    pick: str  # the env.<key> that picks the env within the kind
    picks: str  # what that key may be, in words (for the error)
    options: tuple[Option, ...] = field(default=())
    extra: str | None = None  # the extra its envs need (None: the core)

    def factory_name(self, value: str) -> str:
        """``make_env``'s name for the env ``env.<pick>=value`` picks."""
        return value if self.name == "gym" else f"{self.name}:{value}"

    def valid_pick(self, value: Any) -> bool:
        if not isinstance(value, str) or not value:
            return False
        if self.name == "maze":
            return value in MAZE_TASKS
        if self.name == "dmlab":
            return value in LEVEL_NAMES
        if self.name == "pacman":  # a layout name, a layout's text or a .lay file
            return value in LAYOUT_NAMES or "\n" in value or Path(value).is_file()
        return True  # gym: any id (the env itself says whether it exists)


_RADIUS = Option("radius", "integer", 1, 4, null=True)  # null: the full map / board
ENV_KINDS: dict[str, EnvKind] = {
    "maze": EnvKind("maze", "task", f"one of {', '.join(MAZE_TASKS)}", (
        _RADIUS, Option("frame_skip", "integer", 1), Option("n_actions", "choice", choices=(4, 8)),
        Option("max_steps", "integer", 1, null=True), Option("visited", "flag")), extra="maze"),
    "pacman": EnvKind("pacman", "layout", f"a layout name ({', '.join(LAYOUT_NAMES)}) or a .lay file", (
        _RADIUS, Option("noise", "number", 0.0, 1.0, hi_open=True),
        Option("ghost_policy", "choice", choices=tuple(GHOST_POLICIES)), Option("max_steps", "integer", 1))),
    "dmlab": EnvKind("dmlab", "level", f"one of {', '.join(LEVEL_NAMES)}", (
        Option("obs_size", "choice", choices=(64, 84)), Option("frame_stack", "integer", 1),
        Option("max_steps", "integer", 1, null=True)), extra="dmlab"),
    "gym": EnvKind("gym", "id", "a gymnasium id, e.g. CartPole-v1"),
}
FACTORY_KINDS = tuple(k for k in ENV_KINDS if k != "gym")  # the "<kind>:<arg>" names of make_env
