"""Our runs beside the paper's numbers, and the paper's claims checked with bootstrap intervals.

``write_comparison(runs_dir, out)`` writes ``comparison.md``: per table cell our mean ± std over seeds next
to the paper's, then every pairwise claim the paper makes ("OSFD-DQN beats DQN on X", "adaptive tau beats
fixed tau = 0.5 on X", ...) with the difference of our seed means and its 95% bootstrap interval (seeds
resampled within each method, 10,000 draws, fixed generator). A claim is *supported* when the interval lies
above 0, *contradicted* when it lies below, *not resolved* otherwise (and not judged with one seed a side).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from .collect import Run, find_runs
from .tables import _table, mean_std

# (our env label, our method label) -> (paper mean, paper std, where in the paper)
MAZE = {"u_shape": (0.936, 0.015, 0.309, 0.260, 0.014, 0.001, 1.021, 0.015),
        "s_shape": (0.945, 0.031, 0.650, 0.128, 0.927, 0.026, 0.999, 0.003),
        "spiral": (0.890, 0.017, 0.668, 0.208, 0.864, 0.016, 1.027, 0.004),
        "room": (0.653, 0.175, 0.732, 0.251, 0.682, 0.124, 0.781, 0.081)}
PACMAN = {"pacman-smallGrid r=1": (-436.44, 14.56, -420.33, 27.93, -459.91, 33.74, -272.91, 35.34),
          "pacman-mediumClassic r=1": (-11.63, 16.73, 13.22, 58.29, -29.75, 4.63, 125.97, 8.30),
          "pacman-capsuleClassic r=1 noise=0.1": (-468.83, 1.78, -461.63, 18.44, -469.05, 5.72, -458.26, 1.79),
          "pacman-capsuleClassic r=1 noise=0.3": (-461.55, 0.53, -442.72, 8.06, -455.99, 0.23, -459.23, 0.62),
          "pacman-capsuleClassic r=1 noise=0.5": (-492.57, 0.72, -522.10, 15.89, -471.49, 0.03, -474.12, 1.16)}
DQN_METHODS = ("dqn-ann", "dqn-drqn", "dqn-snn (T=4)", "dqn-osfd")
# Table 3(b): fixed tau 0.1 / 0.5 / 0.9 (OSFD-DQN w/o REPC); its adaptive column equals table 3(a)'s OSFD-DQN.
TAU = {"maze-s_shape r=1": (0.913, 0.961, 0.935), "maze-u_shape r=1": (0.841, 0.952, 0.901),
       "maze-spiral r=1": (0.878, 0.967, 0.894), "pacman-mediumClassic r=1": (87.29, 108.41, 95.98)}
TAU_STD = {"pacman-mediumClassic r=1": (4.88, 5.20, 13.45)}
# Table 2, PPO columns.
PPO = {"maze-s_shape r=1": (2.374, 0.311, 2.988, 0.012), "maze-u_shape r=1": (1.640, 0.225, 2.031, 0.078),
       "pacman-mediumClassic r=1": (643.75, 37.12, 695.81, 35.06),
       # DeepMind Lab rows; ours are the MiniWorld stand-ins (envs.dmlab), not the same tasks or scales
       "dmlab-nav_maze_random_goal": (23.42, 5.83, 25.77, 3.75), "dmlab-nav_maze_static": (42.81, 18.51, 51.20, 5.91),
       "dmlab-seekavoid_arena": (65.65, 7.58, 64.88, 2.21), "dmlab-stairway_to_melon": (128.54, 21.92, 142.24, 18.70)}
# Table 1: training time in hours (DQN, DRQN, DSQN, OSFD-DQN).
PAPER_HOURS = {"pacman-mediumClassic r=1": (5.8, 8.2, 12.6, 3.7), "maze-s_shape r=1": (3.1, 5.9, 9.7, 2.4)}
# Table 1: energy per decision in µJ (DQN, DRQN, DSQN, OSFD-DQN), the same for every environment.
PAPER_ENERGY = {"dqn-ann": 2.85, "dqn-drqn": 7.68, "dqn-snn (T=4)": 0.336, "dqn-osfd": 0.084}


def paper_cells() -> dict[tuple[str, str], tuple[float, float | None, str]]:
    cells: dict[tuple[str, str], tuple[float, float | None, str]] = {}
    for task, vals in MAZE.items():
        for i, method in enumerate(DQN_METHODS):
            cells[(f"maze-{task} r=1", method)] = (vals[2 * i], vals[2 * i + 1], "table 3(a)")
    for env, vals in PACMAN.items():
        for i, method in enumerate(DQN_METHODS):
            cells[(env, method)] = (vals[2 * i], vals[2 * i + 1], "table 3(a)")
    for env, vals in TAU.items():
        stds = TAU_STD.get(env, (None, None, None))
        for tau, v, s in zip((0.1, 0.5, 0.9), vals, stds):
            cells[(env, f"dqn-osfd_fixed (tau={tau})")] = (v, s, "table 3(b)")
    for env, (m0, s0, m1, s1) in PPO.items():
        cells[(env, "ppo-ann")] = (m0, s0, "table 2")
        cells[(env, "ppo-osfd")] = (m1, s1, "table 2")
    return cells


def paper_claims() -> list[tuple[str, str, str]]:
    """(env, the better method per the paper, the other) for each OSFD-vs-baseline pair the paper reports.

    Where the paper has both numbers, the better one is whichever the paper's table puts higher (the
    paper's OSFD does not win every cell); mediumClassic at r=2 (DQN) and the room's tau ablation have no
    numbers in the paper, so there the ordering is the text's general claim.
    """
    paper = paper_cells()
    pairs = []
    for env in [f"maze-{t} r=1" for t in MAZE] + list(PACMAN) + ["pacman-mediumClassic r=2"]:
        pairs += [(env, "dqn-osfd", other) for other in ("dqn-ann", "dqn-drqn", "dqn-snn (T=4)")]
    for env in [*TAU, "maze-room r=1"]:  # room: not in table 3(b); the text says adaptive beats every fixed tau
        pairs += [(env, "dqn-osfd", f"dqn-osfd_fixed (tau={tau})") for tau in (0.1, 0.5, 0.9)]
    pairs += [(env, "ppo-osfd", "ppo-ann") for env in PPO]
    claims = []
    for env, osfd, other in pairs:
        a, b = paper.get((env, osfd)), paper.get((env, other))
        claims.append((env, other, osfd) if a and b and b[0] > a[0] else (env, osfd, other))
    return claims


def bootstrap_diff(a: list[float], b: list[float], reps: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """Difference of means a - b and its 95% percentile interval, resampling seeds within each group."""
    rng = np.random.default_rng(seed)
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    da = x[rng.integers(0, len(x), (reps, len(x)))].mean(1)
    db = y[rng.integers(0, len(y), (reps, len(y)))].mean(1)
    lo, hi = np.percentile(da - db, [2.5, 97.5])
    return float(x.mean() - y.mean()), float(lo), float(hi)


def verdict(lo: float, hi: float) -> str:
    return "supported" if lo > 0 else "contradicted" if hi < 0 else "not resolved"


def _scores(runs: list[Run]) -> dict[tuple[str, str], list[float]]:
    scores: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in runs:
        if r.finished:
            scores[(r.env, r.method)].append(float(r.eval["mean"]))
    return scores


def _fmt(m: float, s: float | None) -> str:
    digits = 3 if abs(m) < 10 else 2
    return f"{m:.{digits}f}" + (f" ± {s:.{digits}f}" if s is not None else "")


def comparison_markdown(runs: list[Run]) -> str:
    scores = _scores(runs)
    paper = paper_cells()
    rows = []
    for key in sorted(set(scores) | {k for k in paper if k[0] in {e for e, _ in scores}}):
        ours = scores.get(key)
        p = paper.get(key)
        rows.append([key[0], key[1], _fmt(*mean_std(ours)) + f" (n={len(ours)})" if ours else "not run",
                     _fmt(p[0], p[1]) + f" ({p[2]})" if p else "-"])
    parts = ["# Reproduction: our runs beside the paper", "",
             "Final policy, 20 deterministic episodes per run; mean ± std over seeds (ours: population std; "
             "the paper: 10 seeds).", "", _table(["env", "method", "ours", "paper"], rows), ""]

    claim_rows, tally = [], defaultdict(int)
    for env, win, lose in paper_claims():
        a, b = scores.get((env, win)), scores.get((env, lose))
        pa, pb = paper.get((env, win)), paper.get((env, lose))
        paper_diff = f"{pa[0] - pb[0]:+.3f}" if pa and pb else "(ordering in the text)"
        if not a or not b:
            continue
        if min(len(a), len(b)) < 2:  # one seed gives no interval
            claim_rows.append([env, f"{win} > {lose}", paper_diff, f"{np.mean(a) - np.mean(b):+.3f}", "too few seeds"])
            continue
        d, lo, hi = bootstrap_diff(a, b)
        v = verdict(lo, hi)
        tally[v] += 1
        claim_rows.append([env, f"{win} > {lose}", paper_diff, f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}]", v])
    parts += ["## The paper's orderings, tested", "",
              "Difference of seed means (winner per the paper minus the other) with a 95% bootstrap interval. "
              f"Of {sum(tally.values())} claims with runs on both sides: {tally['supported']} supported, "
              f"{tally['contradicted']} contradicted, {tally['not resolved']} not resolved at this budget.", "",
              _table(["env", "paper's claim", "paper's difference", "ours [95% CI]", "verdict"], claim_rows), ""]

    t_rows = []
    for env, hours in PAPER_HOURS.items():
        walls = {m: [r.eval["wall_time"] for r in runs if r.finished and r.env == env and r.method == m
                     and "wall_time" in r.eval] for m in DQN_METHODS}
        ann = np.mean(walls["dqn-ann"]) if walls["dqn-ann"] else None
        for method, h in zip(DQN_METHODS, hours):
            if walls[method]:
                w = float(np.mean(walls[method]))
                ratio = f"{w / ann:.2f}" if ann else "-"
                t_rows.append([env, method, f"{w:.0f}", ratio, f"{h}", f"{h / hours[0]:.2f}"])
    if t_rows:
        parts += ["## Training time (table 1)", "",
                  "Ours: wall seconds per run at the study's budget, two runs sharing the 2 cores; the paper: hours.",
                  "", _table(["env", "method", "ours s/run", "ours / ANN", "paper h", "paper / ANN"], t_rows), ""]
    # Energy depends on the input size, so it is averaged per domain (maze, pacman), not over everything.
    energy: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in runs:
        if r.finished and "energy" in r.eval and r.method in PAPER_ENERGY:
            domain = r.config["env"].get("kind", r.env_base)
            energy[(domain, r.method)].append(r.eval["energy"]["energy_pj_per_decision"] * 1e-6)
    e_rows = []
    for domain in sorted({d for d, _ in energy}):
        ann = energy.get((domain, "dqn-ann"))
        for method, paper_uj in PAPER_ENERGY.items():
            if not energy.get((domain, method)):
                continue
            ours = float(np.mean(energy[(domain, method)]))
            ratio = f"{ours / np.mean(ann):.3f}" if ann else "-"
            e_rows.append([domain, method, f"{ours:.4f}", ratio, f"{paper_uj}",
                           f"{paper_uj / PAPER_ENERGY['dqn-ann']:.3f}"])
    if e_rows:
        parts += ["## Energy per decision (DQN runs, evaluation episodes, measured spikes)", "",
                  _table(["domain", "method", "ours µJ", "ours / ANN", "paper µJ (table 1)", "paper / ANN"], e_rows),
                  ""]
    return "\n".join(parts) + "\n"


def write_comparison(runs_dir: Path, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "comparison.md"
    path.write_text(comparison_markdown(find_runs(runs_dir)))
    return path
