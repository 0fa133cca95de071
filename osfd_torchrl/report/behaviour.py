"""What a final greedy policy does, read from ``eval.json``: does it look at its observation at all?

Two signs that it does not. ``replays``: its evaluation episodes (returns and lengths, in order) are those
of a run of another cell on the same layout and seed. The evaluation env is seeded by the run's seed alone
(``training/evaluate.py``), so two runs that act alike at every step play the same episodes whatever their
method or observation noise, and two that act differently almost never do; an evaluation whose episodes
are all alike (a deterministic maze solved by its shortest path) tells nothing and is not matched.
``top_action_share``: the most frequent action's share of the evaluation's steps (discrete actions; 1.0:
one action whatever the policy sees), in runs whose ``eval.json`` records it.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from .collect import Run


def _episodes(run: Run) -> tuple | None:
    """The run's evaluation episodes as (return, length) pairs; None when unfinished, without both lists,
    or with fewer than two distinct episodes (nothing to tell policies apart)."""
    if not run.finished or "returns" not in run.eval or "lengths" not in run.eval:
        return None
    pairs = tuple(zip(run.eval["returns"], run.eval["lengths"]))
    return pairs if len(set(pairs)) > 1 else None


def replays(runs: list[Run]) -> dict[Path, list[Run]]:
    """For each finished run, the runs of other cells (another method or env setting) on the same layout
    and seed that played exactly its evaluation episodes; runs matching none are left out."""
    groups: dict[tuple, list[Run]] = defaultdict(list)
    for r in runs:
        episodes = _episodes(r)
        if episodes is not None:
            groups[(r.env_base, r.seed, episodes)].append(r)
    out: dict[Path, list[Run]] = {}
    for group in groups.values():
        for r in group:
            others = [o for o in group if (o.env, o.method) != (r.env, r.method)]
            if others:
                out[r.path] = others
    return out


def top_action_share(run: Run) -> float | None:
    """The most frequent action's share of the final evaluation's steps; None where not recorded."""
    if not run.finished or "top_action_share" not in run.eval:
        return None
    return float(run.eval["top_action_share"])
