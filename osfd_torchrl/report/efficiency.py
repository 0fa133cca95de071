"""Sample efficiency from ``eval_curve.csv``: the area under the evaluation curve (AUC) and the frames and
training seconds to a threshold.

A run's curve holds the greedy policy's evaluation every ``eval.interval`` frames from frame 0; only
finished runs count (an unfinished run's curve stops early). The AUC is the mean evaluation return over
training: the trapezoidal area under ``mean`` against ``frames`` over the curve's frame span. A threshold
is per env cell (``Run.env``): on the maze a success rate of ``MAZE_SUCCESS``, on Pac-Man the return
midway between the ANN DQN's untrained policy (its frame-0 curve point) and its last curve point, means
over the cell's ANN seeds. A run reaches it at the first curve point where it is met and still met at the
next point (``HOLD`` points in a row: one lucky 5-episode evaluation of a policy that swings between 0%
and 100% is not a policy that has learned). A run whose curve never reaches it is *censored*: it counts
at its last curve point, a lower bound of its true frames and seconds.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from .collect import Run
from .tables import _table, fmt_value, grouped, mean_std

MAZE_SUCCESS = 0.9
HOLD = 2  # curve points in a row at the threshold
ANN = "dqn-ann"  # the Pac-Man threshold's reference method


def auc(curve: list[dict[str, float]], column: str = "mean") -> float | None:
    """Trapezoidal integral of ``column`` over ``frames``, divided by the frame span; None below 2 points."""
    pts = [(row["frames"], row[column]) for row in curve if column in row]
    if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
        return None
    x, y = np.asarray(pts, dtype=float).T
    return float(np.sum((y[1:] + y[:-1]) / 2 * np.diff(x)) / (x[-1] - x[0]))


def run_auc(run: Run) -> float | None:
    """The AUC of a finished run's evaluation return."""
    return auc(run.curve) if run.finished else None


def run_success_auc(run: Run) -> float | None:
    """The AUC of a finished run's evaluation success rate (maze; None where the curve has none)."""
    return auc(run.curve, "success_rate") if run.finished else None


LATE = 0.2  # the last fifth of a run's frames: "late in training"


def late_training(run: Run, column: str = "return_mean") -> float | None:
    """Mean of the training log's ``column`` (its running episode return, or success rate) over the rows of
    the last ``LATE`` of the run's frames: the exploring policy at the end, beside the greedy final one.
    None for an unfinished run or one whose log has no such rows."""
    if not run.finished or not run.metrics:
        return None
    last = max(r["frames"] for r in run.metrics)
    vals = [r[column] for r in run.metrics if r["frames"] >= (1 - LATE) * last and column in r]
    return float(np.mean(vals)) if vals else None


@dataclass(frozen=True)
class Threshold:
    """A cell's sample-efficiency threshold: reached at the first of ``HOLD`` curve points in a row with
    ``column >= value``."""

    column: str | None  # the curve column compared with ``value``
    value: float | None  # None: the cell has no threshold, ``how`` says why
    how: str


@dataclass(frozen=True)
class Reach:
    """Where a run's curve first reached its threshold, or (censored) where it ended."""

    frames: float
    wall_time: float  # the training's seconds (evaluations excluded)
    reached: bool  # False: censored, the run's last curve point (a lower bound)


def pacman_threshold(ann: list[Run]) -> Threshold:
    """Midway between the ANN DQN runs' mean frame-0 curve return and their mean last curve return (the
    same evaluation protocol as every other curve point)."""
    ann = [r for r in ann if r.finished and r.curve and r.curve[0]["frames"] == 0 and "mean" in r.curve[0]]
    if not ann:
        return Threshold("mean", None, "no threshold: no finished ANN DQN run with an evaluation curve in this cell")
    start = float(np.mean([r.curve[0]["mean"] for r in ann]))
    final = float(np.mean([r.curve[-1]["mean"] for r in ann]))
    seeds = f"means over {len(ann)} ANN DQN seed{'s' * (len(ann) > 1)}"
    if final <= start:  # a midpoint below the untrained policy would count every run as reaching it at once
        return Threshold("mean", None, f"no threshold: the ANN DQN's final return {final:.2f} is not above its "
                                       f"untrained return {start:.2f} (curve points; {seeds})")
    value = (start + final) / 2
    return Threshold("mean", value, f"return ≥ {value:.2f}, midway between the ANN DQN's untrained policy "
                                    f"({start:.2f}, frame 0 of its curve) and its last curve point ({final:.2f}); "
                                    f"{seeds}")


def thresholds(runs: list[Run]) -> dict[str, Threshold]:
    """The threshold of each env cell that has a run with a curve."""
    out: dict[str, Threshold] = {}
    for r in runs:
        if not r.curve or r.env in out:
            continue
        kind = r.config["env"].get("kind")
        if kind == "maze":
            out[r.env] = Threshold("success_rate", MAZE_SUCCESS, f"success rate ≥ {MAZE_SUCCESS}")
        elif kind == "pacman":
            out[r.env] = pacman_threshold([x for x in runs if x.env == r.env and x.method == ANN])
        else:
            out[r.env] = Threshold(None, None, f"no threshold defined for {kind} envs")
    return dict(sorted(out.items()))


def reach(curve: list[dict[str, float]], th: Threshold) -> Reach | None:
    """The first of ``HOLD`` curve points in a row at or above the threshold, else the last point (censored);
    None without either."""
    if th.value is None or not any(th.column in row for row in curve):
        return None
    met = [row.get(th.column, -np.inf) >= th.value for row in curve]
    hit = next((curve[i] for i in range(len(curve) - HOLD + 1) if all(met[i:i + HOLD])), None)
    row = hit or curve[-1]
    return Reach(row["frames"], row.get("wall_time", float("nan")), hit is not None)


def reaches(runs: list[Run], ths: dict[str, Threshold]) -> dict[tuple[str, str], list[Reach]]:
    """Per cell (env, method), the ``Reach`` of each finished run with a curve, where the env has a threshold."""
    out: dict[tuple[str, str], list[Reach]] = defaultdict(list)
    for r in runs:
        got = reach(r.curve, ths[r.env]) if r.finished and r.env in ths else None
        if got is not None:
            out[(r.env, r.method)].append(got)
    return dict(out)


def fmt_reach(rs: list[Reach], attr: str) -> str:
    """Mean ± std of ``frames`` or ``wall_time``, marked as a lower bound where a run is censored."""
    m, s = mean_std([getattr(x, attr) for x in rs])
    return f"{m:.0f} ± {s:.0f}" + ("" if all(x.reached for x in rs) else " (lower bound)")


def reached(rs: list[Reach]) -> str:
    """"k/n": how many of the runs reached the threshold."""
    return f"{sum(x.reached for x in rs)}/{len(rs)}"


def _fmt_values(values: list[float]) -> str:
    return fmt_value(*mean_std(values)) if values else "-"


def efficiency_table(runs: list[Run], ths: dict[str, Threshold], with_auc: bool = True) -> str | None:
    """Per cell with curves: the AUCs (``with_auc``) and the frames and seconds to the threshold."""
    rch = reaches(runs, ths)
    rows = []
    for key, group in grouped(runs).items():
        done = [r for r in group if r.finished and r.curve]
        if not done:
            continue
        row = [*key, str(len(done))]
        if with_auc:
            row += [_fmt_values([v for v in map(run_auc, done) if v is not None]),
                    _fmt_values([v for v in map(run_success_auc, done) if v is not None])]
        rs = rch.get(key)
        row += [fmt_reach(rs, "frames"), fmt_reach(rs, "wall_time"), reached(rs)] if rs else ["-", "-", "-"]
        rows.append(row)
    if not rows:
        return None
    auc_cols = ["AUC return", "AUC success rate"] if with_auc else []
    return _table(["env", "method", "runs with a curve", *auc_cols, "frames to threshold", "training s to threshold",
                   "reached"], rows)


def threshold_notes(ths: dict[str, Threshold]) -> list[str]:
    """One markdown line per env cell: its threshold and how it was chosen, or why it has none."""
    return [f"- `{env}`: {th.how}" for env, th in ths.items()]


CENSORED = ("A run that never reaches the threshold counts at its last curve point (its budget): the mean is then "
            "a lower bound, marked \"(lower bound)\", and \"reached\" says how many runs got there.")


SECONDS = ("Seconds depend on the machine's speed when a run was made, which moved between sessions: compare them "
           "across cells only on seeds made together (comparison.md's table-1 sections do).")


def efficiency_section(runs: list[Run]) -> list[str]:
    """The report's "Sample efficiency" section (markdown lines); says so where no run has a curve."""
    parts = ["## Sample efficiency", ""]
    ths = thresholds(runs)
    table = efficiency_table(runs, ths)
    if table is None:
        return parts + ["No curves: no finished run has an `eval_curve.csv` (`eval.interval` > 0 writes one).", ""]
    return parts + [
        "From each finished run's `eval_curve.csv` (the greedy policy evaluated every `eval.interval` frames, from "
        "the untrained policy at frame 0). AUC: the mean evaluation return (and success rate) over training, the "
        "trapezoidal area under the curve divided by its frame span; mean ± std over seeds. Frames and training "
        f"seconds (evaluations excluded) to the first of {HOLD} curve points in a row at the cell's threshold. "
        + CENSORED + " " + SECONDS, "",
        "Thresholds:", "", *threshold_notes(ths), "", table, ""]
