"""Intervals and verdicts for the paper's claims, at a handful of seeds per method.

A claim is a contrast of seed means (``sum_i w_i mean(group_i)``: a difference ``a - b``, or a difference
of differences for the radius and noise sweeps). Its 95% interval is Welch's t interval with the
Welch-Satterthwaite degrees of freedom: at 5 seeds a side it keeps its level, where the percentile
bootstrap over seeds is too narrow (with no true difference, normal samples, 1,000 trials: it called one
in 12% of samples of 5 against 5 and 34% of 2 against 2, Welch's interval in 4.7% and 2.6%;
`tests/test_stats.py` checks Welch's rate). A margin of practical
equivalence per reward scale turns a difference too small to matter into a tie instead of a verdict,
and Holm's correction gives the count that holds over a whole family of claims.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
# A difference inside +-margin is too small to matter, whatever its sign: one percentage point of
# success on the maze and MiniWorld (a success is worth ~1, a decision 1e-4), one food pellet on Pac-Man.
# Chosen from the reward scales, after the Maze-U cells (every method at 100% success, returns 0.0004
# apart) showed that a zero-spread interval otherwise calls a path-length difference a contradiction.
MARGINS = {"maze": 0.01, "dmlab": 0.01, "pacman": 10.0}


@dataclass(frozen=True)
class Contrast:
    point: float
    lo: float
    hi: float
    p: float  # two-sided p-value of "the contrast is 0"


def welch_contrast(groups: list[list[float]], weights: tuple[float, ...], level: float = LEVEL) -> Contrast:
    """``sum_i w_i * mean(group_i)`` and its Welch t interval; every group needs 2 values or more.

    Groups with no spread at all give a zero-width interval at the point (p = 0 unless the point is 0).
    """
    if len(groups) != len(weights) or min(len(g) for g in groups) < 2:
        raise ValueError(f"welch_contrast: {len(groups)} groups of sizes {[len(g) for g in groups]} and "
                         f"{len(weights)} weights; expected one weight per group and >= 2 values per group")
    xs = [np.asarray(g, dtype=float) for g in groups]
    point = float(sum(w * x.mean() for x, w in zip(xs, weights)))
    parts = [w * w * x.var(ddof=1) / len(x) for x, w in zip(xs, weights)]
    se = math.sqrt(sum(parts))
    if se == 0.0:
        return Contrast(point, point, point, 0.0 if point != 0.0 else 1.0)
    df = se ** 4 / sum(v * v / (len(x) - 1) for v, x in zip(parts, xs) if v > 0)
    half = float(stats.t.ppf(0.5 + level / 2, df)) * se
    return Contrast(point, point - half, point + half, float(2 * stats.t.sf(abs(point) / se, df)))


def margin_for(env: str) -> float:
    """The practical-equivalence margin of an env label (``maze-s_shape r=1`` -> the maze's)."""
    return MARGINS.get(env.split("-", 1)[0], 0.0)


def verdict(lo: float, hi: float, margin: float = 0.0) -> str:
    """*tied* when the interval lies inside +-margin (margin > 0), else *supported* above 0,
    *contradicted* below 0, *not resolved* across it."""
    if margin > 0 and -margin < lo and hi < margin:
        return "tied"
    return "supported" if lo > 0 else "contradicted" if hi < 0 else "not resolved"


def holm(pvalues: list[float], alpha: float = 1 - LEVEL) -> list[bool]:
    """Holm's step-down rejections at family-wise level ``alpha``, in the order given."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    out = [False] * len(pvalues)
    for rank, i in enumerate(order):
        if pvalues[i] > alpha / (len(pvalues) - rank):
            break
        out[i] = True
    return out
