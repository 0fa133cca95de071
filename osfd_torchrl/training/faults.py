"""A test hook for fault injection: ``OSFD_PAUSE_AT=<point>@<frames>`` parks the training process at a
named point once its frame counter has reached ``<frames>``, so a test can SIGKILL it exactly there.

Points: ``collection`` (a batch collected, not yet stored or logged), ``replay_dump`` (the replay
buffer's temp file written, not yet renamed), ``checkpoint`` (the checkpoint's temp file written, not
yet renamed over the old one), ``evaluation`` (training done and checkpointed, evaluation started).
The process prints one line ``osfd: paused at <point> (frames <n>)`` on stderr and sleeps until killed.
Unset (always, outside tests) it costs one environment lookup per call.
"""

from __future__ import annotations

import os
import sys
import time

ENV = "OSFD_PAUSE_AT"
POINTS = ("collection", "replay_dump", "checkpoint", "evaluation")


def pause_point(name: str, frames: int) -> None:
    spec = os.environ.get(ENV)
    if not spec:
        return
    point, _, at = spec.partition("@")
    if point == name and frames >= int(at or 0):
        print(f"osfd: paused at {name} (frames {frames})", file=sys.stderr, flush=True)
        while True:
            time.sleep(60)
