"""What a final greedy policy does, read from ``eval.json``: do two cells' runs play one policy?

``replays``: the runs of other cells on the same layout and seed whose evaluation acted like a run's at
every step. The evaluation env is seeded by the run's seed alone (``training/evaluate.py``), so two runs
that take the same actions play the same episodes whatever their method. Two runs whose ``eval.json``
both hold ``actions_sha256`` (the digest of the whole action sequence) match when the digests and the
episodes are equal. Older runs have only their episodes (returns and lengths, in order): they match when
those are equal and at least ``MIN_DISTINCT`` of them differ from each other; fewer tell policies apart
too weakly (on smallGrid every policy dies within 8-16 steps in two or three ways the ghosts decide).
Observation noise is drawn from the env's own generator, so runs at noise 0 and noise > 0, or at other
radii, do not replay each other even when they act alike: such pairs are missed, never invented.
``top_action_share``: the most frequent action's share of the evaluation's steps (discrete actions; 1.0:
the same action at every step), in runs whose ``eval.json`` records it.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from .collect import Run

MIN_DISTINCT = 5  # distinct (return, length) episodes a match on episodes alone needs


def _episodes(run: Run) -> tuple | None:
    """The run's evaluation episodes as (return, length) pairs; None when unfinished, without both lists,
    or with all episodes alike (a solved deterministic maze: nothing to tell policies apart)."""
    if not run.finished or "returns" not in run.eval or "lengths" not in run.eval:
        return None
    pairs = tuple(zip(run.eval["returns"], run.eval["lengths"]))
    return pairs if len(set(pairs)) > 1 else None


def _alike(a: Run, b: Run, episodes: tuple) -> bool:
    """Two runs with equal episodes: the same actions (both digests recorded), or enough distinct episodes."""
    da, db = a.eval.get("actions_sha256"), b.eval.get("actions_sha256")
    if da is not None and db is not None:
        return da == db
    return len(set(episodes)) >= MIN_DISTINCT


def replays(runs: list[Run]) -> dict[Path, list[Run]]:
    """For each finished run, the runs of other cells (another method or env setting) on the same layout
    and seed whose evaluation acted like its own (see the module's text); runs matching none are left out."""
    groups: dict[tuple, list[Run]] = defaultdict(list)
    for r in runs:
        episodes = _episodes(r)
        if episodes is not None:
            groups[(r.env_base, r.seed, episodes)].append(r)
    out: dict[Path, list[Run]] = {}
    for (_, _, episodes), group in groups.items():
        for r in group:
            others = [o for o in group if (o.env, o.method) != (r.env, r.method) and _alike(r, o, episodes)]
            if others:
                out[r.path] = others
    return out


def top_action_share(run: Run) -> float | None:
    """The most frequent action's share of the final evaluation's steps; None where not recorded."""
    if not run.finished or "top_action_share" not in run.eval:
        return None
    return float(run.eval["top_action_share"])
