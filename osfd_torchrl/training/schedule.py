"""When the training loop's recurring work is due: logging, checkpoints, the evaluation curve."""

from __future__ import annotations


class Every:
    """Due once each time the frame count reaches the next multiple of ``interval`` (``interval`` 0: never),
    counted from a run's current frames (a resumed run goes on from where its schedule was)."""

    def __init__(self, interval: int, frames: int = 0) -> None:
        self.interval = int(interval)
        self.next = (frames // self.interval + 1) * self.interval if self.interval else None

    def due(self, frames: int, force: bool = False) -> bool:
        """True (and the next one scheduled, one interval on) when ``frames`` has reached it, or ``force``."""
        if self.next is None or not (force or frames >= self.next):
            return False
        self.next += self.interval
        return True
