"""Our runs beside the paper's numbers, and the paper's claims checked with Welch t intervals.

``write_comparison(runs_dir, out)`` writes ``comparison.md``: per table cell our mean ± std over seeds next
to the paper's, then every pairwise ordering of the paper's tables ("OSFD-DQN beats DQN on X", "adaptive tau
beats fixed tau = 0.5 on X", ...) with the difference of our seed means and its 95% interval (``stats``:
Welch's t interval). A claim is *tied* when the interval lies inside the env's margin of practical
equivalence, else *supported* when it lies above 0, *contradicted* when below, *not resolved* otherwise (and
not judged with one seed a side); each tally also says what holds after Holm's correction over its claims.

Then sample efficiency from the runs' evaluation curves (``efficiency``): the same orderings judged by the
AUC, frames to a threshold, and table 1's "trains faster" as training seconds to that threshold; the final
policy against a uniform-random policy (``<runs_dir>/random/*.json``); the runs whose greedy policy
plays another cell's evaluation episodes (``behaviour``: one policy on both sides of a claim); and the
paper's radius and noise claims as differences of differences. Sections whose data are absent are left out or say so.
"""

from __future__ import annotations

import functools
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from osfd_torchrl.report.behaviour import MIN_DISTINCT, replays, top_action_share
from osfd_torchrl.report.collect import RandomBaseline, Run, find_random, find_runs
from osfd_torchrl.report.efficiency import (
    CENSORED,
    HOLD,
    LATE,
    SECONDS,
    Reach,
    Threshold,
    efficiency_table,
    fmt_reach,
    late_training,
    reached,
    reaches,
    run_auc,
    threshold_notes,
    thresholds,
)
from osfd_torchrl.report.stats import MARGINS, Contrast, holm, margin_for, verdict, welch_contrast
from osfd_torchrl.report.tables import (
    _table,
    cell_values,
    epsilon_mean,
    final_mean,
    fmt_value,
    grouped,
    mean_std,
    setting,
    sweep_cells,
)

# The paper's numbers, one row per table cell with named columns (env and method as the report labels them).
TABLES = Path(__file__).with_name("paper_tables.yaml")
DQN_METHODS = ("dqn-ann", "dqn-drqn", "dqn-snn (T=4)", "dqn-osfd")  # the paper's DQN, DRQN, DSQN, OSFD-DQN
OSFD_METHODS = ("dqn-osfd", "ppo-osfd")


@functools.cache
def paper_tables() -> dict[str, list[dict]]:
    """``paper_tables.yaml``: ``final_return`` (table, env, method, mean, std), ``training_hours`` (table 1:
    env, method, hours) and ``energy_uj`` (table 1: method, uj)."""
    data = yaml.safe_load(TABLES.read_text())
    want = {"final_return": {"table", "env", "method", "mean", "std"}, "training_hours": {"env", "method", "hours"},
            "energy_uj": {"method", "uj"}}
    for key, columns in want.items():
        rows = data.get(key) if isinstance(data, dict) else None
        if not isinstance(rows, list) or not all(isinstance(r, dict) and set(r) == columns for r in rows):
            raise ValueError(f"{TABLES}: {key} must be a list of rows with the columns {sorted(columns)}")
    return data


def paper_cells() -> dict[tuple[str, str], tuple[float, float | None, str]]:
    """(env, method) -> (the paper's mean, its std or None, "table <n>")."""
    return {(r["env"], r["method"]): (r["mean"], r["std"], f"table {r['table']}")
            for r in paper_tables()["final_return"]}


def paper_hours() -> dict[str, tuple[float, ...]]:
    """Table 1's training hours per env, in ``DQN_METHODS`` order."""
    rows = paper_tables()["training_hours"]
    hours = {(r["env"], r["method"]): r["hours"] for r in rows}
    return {env: tuple(hours[(env, m)] for m in DQN_METHODS) for env in dict.fromkeys(r["env"] for r in rows)}


def paper_energy() -> dict[str, float]:
    """Table 1's energy per decision in µJ per method (the same for every environment)."""
    return {r["method"]: r["uj"] for r in paper_tables()["energy_uj"]}


def paper_claims() -> list[tuple[str, str, str]]:
    """(env, the better method per the paper, the other) for each OSFD-vs-baseline pair of the paper's tables
    (3(a), 3(b), 2) in the envs we run: 46 orderings. Each row of another method is paired with the OSFD
    method of its algorithm in the same env (table 3(b)'s fixed taus with table 3(a)'s adaptive OSFD-DQN).

    The better one is whichever the paper's table puts higher (the paper's OSFD does not win every cell).
    Orderings only the text implies (DQN at mediumClassic r=2, tau on the room maze: no numbers in the
    paper; the first edition counted them, 52 in all) are not claims here.
    """
    paper = paper_cells()
    claims = []
    for r in paper_tables()["final_return"]:
        if r["method"] in OSFD_METHODS:
            continue
        env, other = r["env"], r["method"]
        osfd = "ppo-osfd" if other.startswith("ppo-") else "dqn-osfd"
        a, b = paper.get((env, osfd)), paper.get((env, other))
        claims.append((env, other, osfd) if a and b and b[0] > a[0] else (env, osfd, other))
    return claims


@dataclass(frozen=True)
class Judged:
    """A claim's contrast as text with its interval, its verdict (None: a side has one seed) and the
    contrast itself (None likewise)."""

    text: str
    verdict: str | None
    contrast: Contrast | None = None


def judge(groups: list[list[float]], weights: tuple[float, ...], digits: int = 3, margin: float = 0.0) -> Judged:
    """The contrast of the groups' means with its Welch interval and verdict (``margin``: the env's margin
    of practical equivalence, 0 for none); where a group has one value, the point alone and no verdict."""
    if min(len(g) for g in groups) < 2:
        point = sum(w * float(np.mean(g)) for g, w in zip(groups, weights))
        return Judged(f"{point:+.{digits}f}", None)
    c = welch_contrast(groups, weights)
    return Judged(f"{c.point:+.{digits}f} [{c.lo:+.{digits}f}, {c.hi:+.{digits}f}]", verdict(c.lo, c.hi, margin), c)


def tally(judged: list[Judged], what: str = "claims with runs on both sides",
          words: dict[str, str] | None = None) -> str:
    """"Of n claims ...: s supported, c contradicted, t tied, u not resolved at this budget; after Holm's
    correction over the n: ..." (unjudged ones, one seed a side, left out); ``words`` renames the verdicts."""
    done = [j for j in judged if j.verdict]
    t = Counter(j.verdict for j in done)
    w = {v: v for v in ("supported", "contradicted", "tied", "not resolved")} | (words or {})
    tied = f", {t['tied']} {w['tied']} (within the margin)" if t["tied"] else ""
    chance = f", {t[BOTH_AT_CHANCE]} {BOTH_AT_CHANCE} (neither side told apart from random)" \
        if t[BOTH_AT_CHANCE] else ""
    text = (f"Of {len(done)} {what}: {t['supported']} {w['supported']}, {t['contradicted']} "
            f"{w['contradicted']}{tied}{chance}, {t['not resolved']} {w['not resolved']} at this budget.")
    if len(done) > 1:
        keep = holm([j.contrast.p for j in done])
        up = sum(k and j.verdict == "supported" for k, j in zip(keep, done))
        down = sum(k and j.verdict == "contradicted" for k, j in zip(keep, done))
        text += (f" With Holm's correction over these {len(done)} (family-wise 5%): {up} {w['supported']}, "
                 f"{down} {w['contradicted']}.")
    return text


def _episodes_of(runs: list[Run]) -> dict[tuple[str, str], str]:
    """Per cell, the final evaluation's episodes per run as the runs' eval.json say (``"20"``; ``"10-20"``
    where they differ)."""
    got: dict[tuple[str, str], set[int]] = defaultdict(set)
    for r in runs:
        if r.finished and isinstance(r.eval.get("episodes"), int):
            got[(r.env, r.method)].add(r.eval["episodes"])
    return {k: (str(min(v)) if len(v) == 1 else f"{min(v)}-{max(v)}") for k, v in got.items()}


def _cells_section(scores: dict[tuple[str, str], list[float]], runs: list[Run] = (), status: str = "") -> list[str]:
    paper = paper_cells()
    episodes = _episodes_of(list(runs))
    rows = []
    for key in sorted(set(scores) | {k for k in paper if k[0] in {e for e, _ in scores}}):
        ours = scores.get(key)
        p = paper.get(key)
        rows.append([key[0], key[1], fmt_value(*mean_std(ours)) + f" (n={len(ours)})" if ours else "not run",
                     episodes.get(key, "-"), fmt_value(p[0], p[1]) + f" ({p[2]})" if p else "-"])
    return ["# Reproduction: our runs beside the paper", "", *([status, ""] if status else []),
            "Final policy, deterministic episodes (per run: the episodes column, from the runs' eval.json); "
            "mean ± std over seeds (ours: population std; the paper: 10 seeds). The paper's Pac-Man rows of table "
            "3(a) are read as radius 1; its table 1 gives other means for mediumClassic at r=1 (DQN -123.4, DRQN "
            "-24.3, DSQN -141.3, OSFD-DQN -12.6: the same ordering), so the paper's values there are uncertain.", "",
            _table(["env", "method", "ours", "episodes per run", "paper"], rows), ""]


def at_chance(scores: dict[tuple[str, str], list[float]], baselines: list[RandomBaseline]) -> set[tuple[str, str]]:
    """The cells (env, method) not told apart from a uniform-random policy: the 95% Welch interval of the
    cell's seeds against the random policy's episodes lies inside the env's margin of practical equivalence."""
    pooled: dict[str, list[float]] = defaultdict(list)
    for b in baselines:
        pooled[b.env] += b.returns
    return {(env, method) for (env, method), ours in scores.items()
            if pooled.get(env) and judge([ours, pooled[env]], (1, -1), margin=margin_for(env)).verdict == "tied"}


BOTH_AT_CHANCE = "both at chance"
RESOLVED = ("supported", "contradicted", "tied", BOTH_AT_CHANCE)


def _judged_claims(scores: dict[tuple[str, str], list[float]], with_paper: bool,
                   chance: set[tuple[str, str]] = frozenset()) -> tuple[list[list[str]], list]:
    """A row per paper claim with runs on both sides, and their ``Judged``; a claim whose two cells are both
    in ``chance`` (``at_chance``) is *both at chance*, whatever its interval: neither method learned there,
    so a tie of the two is not a tie of learners."""
    paper = paper_cells()
    rows, verdicts = [], []
    for env, win, lose in paper_claims():
        a, b = scores.get((env, win)), scores.get((env, lose))
        if not a or not b:
            continue
        j = judge([a, b], (1, -1), margin=margin_for(env))
        if j.verdict and (env, win) in chance and (env, lose) in chance:
            j = Judged(j.text, BOTH_AT_CHANCE, j.contrast)
        verdicts.append(j)
        # every claim is an ordering of two numbers of the paper's tables (paper_claims)
        paper_diff = [f"{paper[(env, win)][0] - paper[(env, lose)][0]:+.3f}"] if with_paper else []
        rows.append([env, f"{win} > {lose}", *paper_diff, j.text, j.verdict or "too few seeds"])
    return rows, verdicts


# The study's first stage: 5 seeds a cell. Cells whose orderings it left unresolved got more seeds
# (study/reproduce_more_seeds.yaml); the verdict at the first seeds stays beside the final one.
FIRST_SEEDS = 5


def resolved_line(verdicts: list[Judged]) -> str:
    """``resolved orderings: N of M`` (supported, contradicted, tied or both at chance, of those judged)."""
    judged = [j for j in verdicts if j.verdict]
    return f"resolved orderings: {sum(j.verdict in RESOLVED for j in judged)} of {len(judged)}"


def _claims_section(scores: dict[tuple[str, str], list[float]],
                    first: dict[tuple[str, str], list[float]] | None = None,
                    chance: set[tuple[str, str]] = frozenset(),
                    first_chance: set[tuple[str, str]] = frozenset(),
                    epsilon: tuple[str, dict, set] | None = None) -> list[str]:
    """The claims table; ``first``: the same cells at their first ``FIRST_SEEDS`` seeds, shown as a column
    (with its tally) when some claim's cell has more seeds than that; ``chance``: the cells at chance
    (``at_chance``), for the *both at chance* verdict; ``epsilon``: (label, the cells' epsilon-greedy
    evaluation returns, their cells at chance), shown as two more columns with their own tally."""
    rows, verdicts = _judged_claims(scores, with_paper=True, chance=chance)
    header = ["env", "paper's claim", "paper's difference", "ours [95% CI]", "verdict"]
    eps_text = ""
    if epsilon is not None:
        label, eps_scores, eps_chance = epsilon
        eps_rows, eps_verdicts = _judged_claims(eps_scores, with_paper=False, chance=eps_chance)
        by_claim = {(r[0], r[1]): r[2:] for r in eps_rows}
        rows = [[*r, *by_claim.get((r[0], r[1]), ["-", "-"])] for r in rows]
        header += [f"{label} [95% CI]", f"verdict ({label})"]
        tallied = tally(eps_verdicts)
        eps_text = (f" Judged by the {label} evaluation (the same boards, a uniform random action with that "
                    f"probability per step: DQN's own protocol; secondary): " + tallied[0].lower() + tallied[1:]
                    + f" `{label}: {resolved_line(eps_verdicts)}`.")
    second_look = ""
    if first is not None and any(len(v) > len(first.get(k, [])) for k, v in scores.items()):
        first_rows, first_verdicts = _judged_claims(first, with_paper=True, chance=first_chance)
        at_first = {(r[0], r[1]): r[-1] for r in first_rows}
        rows = [[*r, at_first.get((r[0], r[1]), "-")] for r in rows]
        header.append(f"verdict at seeds 0-{FIRST_SEEDS - 1}")
        before = tally(first_verdicts)
        second_look = (f" Some cells have more than {FIRST_SEEDS} seeds (the orderings left unresolved at "
                       f"{FIRST_SEEDS} seeds got more; the last column is their verdict before): at seeds 0-"
                       f"{FIRST_SEEDS - 1} alone, " + before[0].lower() + before[1:]
                       + " An ordering judged again after more seeds is a second look at the same question: "
                       "its 95% interval holds at 95% for one look, not two.")
    return ["## The paper's orderings, tested", "",
            f"The paper's tables make {len(paper_claims())} orderings in the envs this project runs. Difference of "
            "seed means (winner per the paper minus the other) with its 95% Welch t interval; "
            + MARGIN_NOTE + " " + tally(verdicts) + second_look + eps_text, "", f"`{resolved_line(verdicts)}`", "",
            _table(header, rows), ""]


MARGIN_NOTE = ("*tied*: the interval lies inside the margin of practical equivalence, "
               f"±{MARGINS['maze']:g} of return on the maze and MiniWorld (one percentage point of success), "
               f"±{MARGINS['pacman']:g} on Pac-Man (one food pellet): the paper's claimed difference is not there, "
               "whatever the sign.")
NO_CURVES = "No curves: no finished run has an `eval_curve.csv` (`eval.interval` > 0 writes one)."


def _at_first_seeds(runs: list[Run], measure: Callable, judged: Callable[[dict], list]) -> str:
    """" At seeds 0-4 alone, of n ...": the tally ``judged`` gives on the runs of the first ``FIRST_SEEDS``
    seeds, when some cell has more seeds than that (a verdict shown beside a later one); else ""."""
    every = cell_values(runs, measure)
    first = cell_values([r for r in runs if r.seed < FIRST_SEEDS], measure)
    if not any(len(v) > len(first.get(k, [])) for k, v in every.items()):
        return ""
    text = tally(judged(first))
    return f" At seeds 0-{FIRST_SEEDS - 1} alone: " + text[0].lower() + text[1:]


def _auc_claims_section(runs: list[Run], staged: bool = True) -> list[str]:
    title = ["## Sample efficiency: the paper's orderings judged by AUC", ""]
    aucs = cell_values(runs, run_auc)
    if not aucs:
        return title + [NO_CURVES, ""]
    rows, verdicts = _judged_claims(aucs, with_paper=False)
    if not rows:
        return []
    first = _at_first_seeds(runs, run_auc, lambda cells: _judged_claims(cells, with_paper=False)[1]) if staged else ""
    return title + [
        "The same orderings (the paper states them of the final policy) judged by each run's AUC: the mean "
        "evaluation return over training (trapezoidal area under `eval_curve.csv`'s return over its frame span). "
        "Difference of seed means, winner per the paper minus the other, 95% Welch t interval; the same margins. "
        + tally(verdicts) + first, "", _table(["env", "paper's claim", "AUC difference [95% CI]", "verdict"], rows),
        ""]


def _threshold_section(runs: list[Run], ths: dict[str, Threshold]) -> list[str]:
    table = efficiency_table(runs, ths, with_auc=False)
    if table is None:
        return []
    return ["## Frames to threshold", "",
            f"Per run, the first of {HOLD} points in a row of its evaluation curve at the cell's threshold (held, not "
            "touched once): its frames and its training "
            "seconds (evaluations excluded); mean ± std over seeds. " + CENSORED + " " + SECONDS, "",
            "Thresholds:", "", *threshold_notes(ths), "", table, ""]


def _same_session_runs(runs: list[Run], env: str) -> tuple[list[Run], list[int]]:
    """The env's finished DQN runs of the seeds every DQN method there has, and those seeds. Seconds compare
    fairly only between runs made in the same sessions: the machine's speed moved between sessions, the study
    runs a seed of every cell of a sweep before the next seed, and a cell's extra seeds ran later."""
    done = [r for r in runs if r.finished and r.env == env and r.method in DQN_METHODS]
    per_method = [{r.seed for r in done if r.method == m} for m in DQN_METHODS]
    shared = set.intersection(*[s for s in per_method if s]) if done else set()
    return [r for r in done if r.seed in shared], sorted(shared)


def _seed_note(seeds_of: dict[str, list[int]]) -> str:
    return "; ".join(f"`{env}` seeds {', '.join(map(str, seeds))}" for env, seeds in seeds_of.items() if seeds)


SAME_SEEDS = ("Seconds are compared only on the seeds every method of the env ran ({}): the machine's speed moved "
              "between sessions (seconds for the same cell and budget differ several-fold between them), and "
              "the study runs a seed of every cell of a sweep in the same sessions, while a cell's extra seeds "
              "ran later.")


def _training_time_section(runs: list[Run]) -> list[str]:
    rows, seeds_of = [], {}
    for env, hours in paper_hours().items():
        same, seeds_of[env] = _same_session_runs(runs, env)
        walls = {m: [r.eval["wall_time"] for r in same if r.method == m and "wall_time" in r.eval]
                 for m in DQN_METHODS}
        ann = np.mean(walls["dqn-ann"]) if walls["dqn-ann"] else None
        for method, h in zip(DQN_METHODS, hours):
            if walls[method]:
                w = float(np.mean(walls[method]))
                ratio = f"{w / ann:.2f}" if ann else "-"
                rows.append([env, method, f"{w:.0f}", ratio, f"{h}", f"{h / hours[0]:.2f}"])
    if not rows:
        return []
    return ["## Training time (table 1)", "",
            "Ours: wall seconds per run at the study's budget, two runs sharing the 2 cores; the paper: hours. "
            + SAME_SEEDS.format(_seed_note(seeds_of)),
            "", _table(["env", "method", "ours s/run", "ours / ANN", "paper h", "paper / ANN"], rows), ""]


def _wall_to_threshold(env: str, hours: tuple[float, ...], rch: dict[tuple[str, str], list[Reach]]
                       ) -> tuple[list[list[str]], list[list[str]], list[str | None]]:
    """One env of table 1: a row per method (seconds to the threshold) and a claim row per baseline."""
    rows = [[env, m, fmt_reach(rch[(env, m)], "wall_time"), reached(rch[(env, m)]), f"{h}"]
            for m, h in zip(DQN_METHODS, hours) if rch.get((env, m))]
    osfd = rch.get((env, "dqn-osfd"), [])
    claims, verdicts = [], []
    for other, h in zip(DQN_METHODS[:3], hours):
        theirs = rch.get((env, other), [])
        if osfd and theirs:
            j = censored_judge(theirs, osfd)
            verdicts.append(j)
            claims.append([env, f"dqn-osfd reaches the threshold in less wall time than {other}",
                           f"{h - hours[3]:+.1f} h", j.text, j.verdict or "too few seeds"])
    return rows, claims, verdicts


def censored_judge(slower: list[Reach], faster: list[Reach]) -> Judged:
    """"``faster`` reaches the threshold in less training time than ``slower``", judged on seconds, where a
    censored run's seconds are a lower bound: a censored ``faster`` run can only be slower than it looks, so
    it voids a *supported*; a censored ``slower`` run voids a *contradicted*."""
    j = judge([[x.wall_time for x in slower], [x.wall_time for x in faster]], (1, -1), digits=1)
    void = ((j.verdict == "supported" and not all(x.reached for x in faster))
            or (j.verdict == "contradicted" and not all(x.reached for x in slower)))
    return Judged(j.text, "not resolved", j.contrast) if void else j


def _time_to_threshold_section(runs: list[Run], ths: dict[str, Threshold]) -> list[str]:
    """Table 1's "trains faster" as training seconds to the cell's threshold, and OSFD's lead judged."""
    rows, claims, verdicts, seeds_of = [], [], [], {}
    for env, hours in paper_hours().items():
        if ths.get(env) and ths[env].value is not None:
            same, seeds_of[env] = _same_session_runs(runs, env)
            more = _wall_to_threshold(env, hours, reaches(same, ths))
            rows, claims, verdicts = rows + more[0], claims + more[1], verdicts + more[2]
    notes = [f"- `{env}`: {ths[env].how}" for env in paper_hours() if env in ths and ths[env].value is None]
    if not rows and not notes:
        return []
    parts = ["## Training time to the threshold (table 1, \"trains faster\")", "",
             "Training seconds (evaluations excluded) to the cell's threshold (see \"Frames to threshold\"), not "
             "seconds per frame: a method that learns in fewer frames counts as faster. " + CENSORED + " A censored "
             "OSFD run makes its lead look larger than it is (so it leaves a lead unresolved); a censored other run, "
             "smaller (so it leaves a deficit unresolved). " + SAME_SEEDS.format(_seed_note(seeds_of)), ""]
    parts += [*notes, ""] if notes else []
    parts += [_table(["env", "method", "training s to threshold", "reached", "paper h (whole run)"], rows), ""
              ] if rows else []
    if claims:
        parts += ["The other method's seconds minus OSFD's, 95% Welch t interval. " + tally(verdicts), "",
                  _table(["env", "claim", "paper (other - OSFD)", "ours s (other - OSFD) [95% CI]", "verdict"],
                         claims), ""]
    return parts


def _energy_section(runs: list[Run]) -> list[str]:
    # Energy depends on the input size, so it is averaged per domain (maze, pacman) over table 1's setting
    # (radius 1, no noise), not over the radius and noise sweeps' other inputs.
    energy: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in runs:
        env = r.config["env"]
        if (r.finished and "energy" in r.eval and r.method in paper_energy() and env.get("radius") == 1
                and not env.get("noise")):
            domain = env.get("kind", r.env_base)
            energy[(domain, r.method)].append(r.eval["energy"]["energy_pj_per_decision"] * 1e-6)
    rows = []
    for domain in sorted({d for d, _ in energy}):
        ann = energy.get((domain, "dqn-ann"))
        for method, paper_uj in paper_energy().items():
            if not energy.get((domain, method)):
                continue
            ours = float(np.mean(energy[(domain, method)]))
            ratio = f"{ours / np.mean(ann):.3f}" if ann else "-"
            rows.append([domain, method, f"{ours:.4f}", ratio, f"{paper_uj}",
                         f"{paper_uj / paper_energy()['dqn-ann']:.3f}"])
    if not rows:
        return []
    return ["## Energy per decision (DQN runs at radius 1 without noise, evaluation episodes, measured spikes)", "",
            _table(["domain", "method", "ours µJ", "ours / ANN", "paper µJ (table 1)", "paper / ANN"], rows), ""]


def _final_success(run: Run) -> float | None:
    return float(run.eval["success_rate"]) if run.finished and "success_rate" in run.eval else None


def _greedy_vs_training_section(runs: list[Run]) -> list[str]:
    """Per cell: the greedy final policy beside the training episodes of the last ``LATE`` of the frames
    (the same network, exploring: epsilon-greedy for DQN, sampled actions for PPO), and the greedy
    policy's top-action share where recorded."""
    columns = [cell_values(runs, final_mean), cell_values(runs, late_training),
               cell_values(runs, _final_success), cell_values(runs, lambda r: late_training(r, "success_rate")),
               cell_values(runs, top_action_share)]
    rows = []
    for key in sorted(columns[0]):
        if key not in columns[1]:
            continue
        vals = [fmt_value(*mean_std(c[key])) if key in c else "-" for c in columns]
        if key in columns[4] and len(columns[4][key]) < len(columns[0][key]):
            vals[4] += f" (n={len(columns[4][key])})"
        rows.append([key[0], key[1], str(len(columns[0][key])), *vals])
    if not rows:
        return []
    late = f"last {LATE:.0%} of the frames"
    return ["## The greedy final policy beside the last training episodes", "",
            "The final evaluation is greedy (deterministic); the training episodes of the " + late + " are the "
            "same network exploring (epsilon-greedy for DQN, at its final epsilon; sampled actions for PPO), from "
            "the training log (`metrics.csv`'s running return and success rate). A greedy policy far below its "
            "own training episodes has values good enough to act on with a little noise but gets stuck without "
            "it (loops); one below them both has not learned the task. The top-action share is the greedy "
            "policy's most frequent action's share of its evaluation steps (1.0: the same action at every step; "
            "recorded in `eval.json` by runs made since it was added, n says how many). Mean ± std over seeds; "
            "not a claim of the paper, a reading aid for the tables above.", "",
            _table(["env", "method", "n", "greedy final return", f"training return ({late})",
                    "greedy final success", f"training success ({late})", "greedy top-action share"], rows), ""]


def _replay_section(runs: list[Run]) -> list[str]:
    """Per cell with such runs: how many of its runs played exactly the evaluation episodes of a run of
    another cell (same layout and seed; ``behaviour.replays``); then each such group of runs, and the
    claims with one policy on every side for some seeds."""
    matched = replays(runs)
    cells = grouped([r for r in runs if r.finished])
    rows = []
    for key, group in cells.items():
        hits = [r for r in group if r.path in matched]
        if not hits:
            continue
        others = {(o.env, o.method) for r in hits for o in matched[r.path]}
        shares = [s for s in map(top_action_share, hits) if s is not None]
        share = fmt_value(*mean_std(shares)) + f" (n={len(shares)})" if shares else "not recorded"
        rows.append([key[0], key[1], f"{len(hits)} of {len(group)}", str(len(others)), share])
    if not rows:
        return []
    by_path = {r.path: r for r in runs}
    groups: dict[tuple, list[Run]] = {}
    for path, others in matched.items():
        members = sorted([*others, by_path[path]], key=lambda r: str(r.path))
        groups.setdefault(tuple(str(r.path) for r in members), members)
    group_rows = [[m[0].env_base, str(m[0].seed), str(len(m)), str(len({(r.env, r.method) for r in m})),
                   fmt_value(float(m[0].eval["mean"]))]
                  for m in sorted(groups.values(), key=lambda m: (m[0].env_base, m[0].seed))]
    claim_rows = _one_policy_claims(runs, cells, matched)
    claims = ["Claims with one policy on every side for some seeds (their runs all play each other's "
              "episodes): the paper's orderings above and the noise claims below (their lowest and highest "
              "noise cells).", "",
              _table(["env", "claim", "seeds with runs on every side", "seeds with one policy on every side"],
                     claim_rows), ""] if claim_rows else []
    return ["## Final policies that play another cell's episodes", "",
            "A run is counted when its greedy evaluation acted at every step like a run of another cell on the "
            "same layout and seed: the evaluation env is seeded by the seed alone, so such runs play the same "
            "episodes whatever their method. Runs that record the digest of their action sequence "
            "(`actions_sha256` in `eval.json`) match when the digests and episodes are equal; older runs when "
            f"their episodes (returns and lengths, in order) are equal and at least {MIN_DISTINCT} of them "
            "distinct (fewer tell policies apart too weakly). For those seeds a claim between the two cells "
            "compares one policy with itself, and its interval says nothing about the methods. Top-action "
            "share as above.", "",
            _table(["env", "method", "runs", "other cells matched", "their top-action share"], rows), "",
            "Each group of runs that played the same episodes:", "",
            _table(["layout", "seed", "runs", "cells", "their return"], group_rows), "", *claims]


def _one_policy_claims(runs: list[Run], cells: dict[tuple[str, str], list[Run]],
                       matched: dict[Path, list[Run]]) -> list[list[str]]:
    """Per claim whose cells hold, for some seed, runs that all replay each other: (env, claim, seeds with
    a run in every cell, such seeds). The claims: the paper's orderings, and the noise claims at the ends
    ``_sweep_claims`` judges them on (``_ends``)."""
    by_seed = {key: {r.seed: r for r in group} for key, group in cells.items()}
    claims = [(env, f"{win} > {lose}", [(env, win), (env, lose)]) for env, win, lose in paper_claims()]
    label = {(r.env_base, setting(r.config["env"], "radius"), float(r.config["env"].get("noise") or 0)): r.env
             for r in runs}
    for (base, radius), by_x in sweep_cells(runs, "noise", "radius", lambda r: r.seed if r.finished else None).items():
        for other in ("dqn-ann", "dqn-drqn"):
            ends = _ends(by_x, "dqn-osfd", other)
            if ends is not None:
                lo, hi = label[(base, radius, ends[0])], label[(base, radius, ends[1])]
                claims.append((f"{base} (radius={radius})", _sweep_columns("noise", other, *ends)[0],
                               [(lo, "dqn-osfd"), (lo, other), (hi, "dqn-osfd"), (hi, other)]))
    rows = []
    for env, claim, keys in claims:
        seeds = set.intersection(*(set(by_seed.get(k, {})) for k in keys))
        alike = [s for s in seeds if _one_policy([by_seed[k][s] for k in keys], matched)]
        if alike:
            rows.append([env, claim, str(len(seeds)), str(len(alike))])
    return rows


def _one_policy(members: list[Run], matched: dict[Path, list[Run]]) -> bool:
    """Whether every run of ``members`` replays every other one."""
    return all(b.path in {o.path for o in matched.get(a.path, [])} for a in members for b in members if a is not b)


RANDOM_VERDICT = {"supported": "above random", "contradicted": "below random", "tied": "as random",
                  "not resolved": "not resolved"}


def _random_section(scores: dict[tuple[str, str], list[float]], baselines: list[RandomBaseline]) -> list[str]:
    """Each method's final return minus a uniform-random policy's on the same env cell."""
    pooled: dict[str, list[float]] = defaultdict(list)
    for b in baselines:  # several files for one env (other seeds) are pooled episodes
        pooled[b.env] += b.returns
    rows, verdicts = [], []
    for (env, method), ours in sorted(scores.items()):
        rnd = pooled.get(env)
        if not rnd:
            continue
        j = judge([ours, rnd], (1, -1), margin=margin_for(env))
        verdicts.append(j)
        rows.append([env, method, str(len(ours)), fmt_value(float(np.mean(ours))),
                     f"{fmt_value(*mean_std(rnd))} ({len(rnd)} episodes)", j.text,
                     RANDOM_VERDICT.get(j.verdict, "too few seeds")])
    if not rows:
        return []
    return ["## Learning above random", "",
            "The final policy's mean return minus a uniform-random policy's on the same env cell "
            "(`random/*.json`), with a 95% Welch t interval (the method's seeds against the random policy's "
            "episodes); *as random*: inside the margin of practical equivalence. "
            + tally(verdicts, "cells with a random baseline", RANDOM_VERDICT), "",
            _table(["env", "method", "n", "ours", "random (mean ± std)", "ours - random [95% CI]", "verdict"], rows),
            ""]


# Difference-of-differences claims over a sweep; the groups are [osfd@lo, other@lo, osfd@hi, other@hi].
RADIUS_WEIGHTS = (1, -1, -1, 1)  # (osfd - other)@lo - (osfd - other)@hi: OSFD's lead shrinks as the window grows
NOISE_WEIGHTS = (-1, 1, 1, -1)  # (other@lo - other@hi) - (osfd@lo - osfd@hi): OSFD loses less to noise


def _ends(by_x: dict[float, dict[str, list[float]]], osfd: str, other: str
          ) -> tuple[float, float, list[list[float]]] | None:
    """The smallest and largest setting where both methods have runs, and the four groups; None with fewer
    than two such settings."""
    xs = [x for x, methods in by_x.items() if methods.get(osfd) and methods.get(other)]
    if len(xs) < 2:
        return None
    lo, hi = min(xs), max(xs)
    return lo, hi, [by_x[lo][osfd], by_x[lo][other], by_x[hi][osfd], by_x[hi][other]]


def _sweep_columns(key: str, other: str, lo: float, hi: float, groups: list[list[float]]) -> list[str]:
    """The claim and its two sides: OSFD's lead at each end (radius), or each method's loss (noise)."""
    m = [float(np.mean(g)) for g in groups]
    if key == "radius":
        return [f"dqn-osfd's lead over {other}: r={lo:g} > r={hi:g}", f"{m[0] - m[1]:+.3f}", f"{m[2] - m[3]:+.3f}"]
    return [f"dqn-osfd loses less than {other} from noise {lo:g} to {hi:g}", f"{m[0] - m[2]:+.3f}",
            f"{m[1] - m[3]:+.3f}"]


def _sweep_claims(runs: list[Run], key: str, others: tuple[str, ...], measures: list[tuple[str, Callable]]
                  ) -> tuple[list[list[str]], list[str | None]]:
    """Radius (``key="radius"``): OSFD's lead at the smallest radius exceeds its lead at the largest.
    Noise: OSFD's loss from the lowest noise to the highest is smaller than the other method's."""
    fixed, weights = ("noise", RADIUS_WEIGHTS) if key == "radius" else ("radius", NOISE_WEIGHTS)
    rows, verdicts = [], []
    for name, measure in measures:
        for (base, fixed_value), by_x in sweep_cells(runs, key, fixed, measure).items():
            for other in others:
                ends = _ends(by_x, "dqn-osfd", other)
                if ends is None:
                    continue
                claim, *sides = _sweep_columns(key, other, *ends)
                j = judge(ends[2], weights, margin=margin_for(base))
                verdicts.append(j)
                rows.append([f"{base} ({fixed}={fixed_value})", claim, name, *sides, j.text,
                             j.verdict or "too few seeds"])
    return rows, verdicts


def _sweep_section(runs: list[Run]) -> list[str]:
    measures = [("final", final_mean)] + ([("AUC", run_auc)] if cell_values(runs, run_auc) else [])
    radius, rv = _sweep_claims(runs, "radius", ("dqn-ann", "dqn-drqn"), measures)
    # noise: against the "traditional baselines such as DQN" of the paper's text; not against DSQN, which its
    # own table 3(a) shows losing less than OSFD-DQN from noise 0.1 to 0.5 on both layouts
    noise, nv = _sweep_claims(runs, "noise", ("dqn-ann", "dqn-drqn"), measures)
    if not radius and not noise:
        return []
    parts = ["## Beyond the tables: radius and noise", "",
             "Differences of differences of seed means with their 95% Welch t interval (the same margins); "
             "\"final\": the final policy's return, \"AUC\": the evaluation curve's mean return. Not "
             "counted in the tally above. " + tally(rv + nv, "radius and noise claims with runs"), ""]
    if radius:
        parts += ["### Radius: OSFD's advantage is largest under the smallest window", "",
                  "Advantage(r) = mean(dqn-osfd) - mean(other) at radius r, at the smallest and the largest radius "
                  "run; the claim: advantage(smallest) - advantage(largest) > 0.", "",
                  _table(["env", "claim", "measure", "advantage (smallest r)", "advantage (largest r)",
                          "difference [95% CI]", "verdict"], radius), ""]
    if noise:
        parts += ["### Noise: OSFD degrades least (fig. 8)", "",
                  "Degradation = mean at the lowest noise - mean at the highest, per method; the claim: "
                  "degradation(other) - degradation(dqn-osfd) > 0.", "",
                  _table(["env", "claim", "measure", "degradation dqn-osfd", "degradation other",
                          "difference [95% CI]", "verdict"], noise), ""]
    return parts


def _sensitivity_section(runs: list[Run]) -> list[str]:
    """Each sensitivity cell against the default ``osfd`` of the same algorithm and env: final return, AUC,
    final success and the last training episodes' success, with the difference of seed means and its Welch
    interval for the first two."""
    sens = sorted({(r.env, r.method, r.config["algo"]["name"]) for r in runs if r.is_sensitivity})
    if not sens:
        return []
    measures = [("final return", cell_values(runs, final_mean)), ("AUC", cell_values(runs, run_auc)),
                ("greedy final success", cell_values(runs, _final_success)),
                ("training success (last episodes)", cell_values(runs, lambda r: late_training(r, "success_rate")))]
    rows, verdicts = [], []
    for env, method, algo in sens:
        default = f"{algo}-osfd"
        for name, values in measures:
            a, b = values.get((env, method)), values.get((env, default))
            if not a:
                continue
            side = [fmt_value(*mean_std(a)) + f" (n={len(a)})", fmt_value(*mean_std(b)) + f" (n={len(b)})" if b
                    else "not run"]
            if b and name in ("final return", "AUC"):
                j = judge([a, b], (1, -1), margin=margin_for(env))
                verdicts.append(j)
                rows.append([env, f"{method} - {default}", name, *side, j.text, j.verdict or "too few seeds"])
            else:
                rows.append([env, f"{method} - {default}", name, *side, "-", "-"])
    if not rows:  # none finished yet
        return []
    return ["## Sensitivity: OSFD with another leak range", "",
            "Not the paper's configuration (the paper does not give tau_min / tau_max; ours default to 0.1 / 0.9): "
            "the same OSFD network and budget with the leak range the method label names, against the default "
            "OSFD of the same env. Kept out of every table, claim and tally above. Difference of seed means "
            "with its 95% Welch t interval; " + tally(verdicts, "contrasts with runs on both sides"), "",
            _table(["env", "contrast", "measure", "sensitivity run", "default osfd", "difference [95% CI]",
                    "verdict"], rows), ""]


def _code_versions_section(runs: list[Run]) -> list[str]:
    """The cells whose runs were made at more than one commit (``run.json``), with the commits and how many
    runs each made: outcomes per seed change with the training code, so such a cell pools versions. Runs
    that record a training-code digest are pooled only at one (``collect.check_alike`` refuses two)."""
    cells: dict[tuple[str, str], Counter] = defaultdict(Counter)
    for r in runs:
        commit = (r.info or {}).get("commit")
        cells[(r.env, r.method)][(r.training_code or (commit or "unknown")[:7])] += 1
    mixed = [(k, c) for k, c in sorted(cells.items()) if len(c) > 1]
    digests = sorted({r.training_code for r in runs if r.training_code})
    if not mixed and not digests:
        return []
    lines = ["## Code versions", ""]
    if digests:
        lines += [f"Runs with a training-code digest (run.json `training_code`): {', '.join(digests)}.", ""]
    if mixed:
        lines += [f"{len(mixed)} of {len(cells)} cells pool runs made at more than one commit (short hash: runs); "
                  "a seed's outcome can change with the training code, so these cells mix versions:", "",
                  _table(["env", "method", "commits (runs)"],
                         [[e, m, ", ".join(f"{v} ({n})" for v, n in c.most_common())] for (e, m), c in mixed]), ""]
    return lines


def epsilon_label(runs: list[Run]) -> str | None:
    """``"epsilon 0.05"`` where finished runs hold an epsilon-greedy evaluation (``"epsilon-greedy"`` where
    their epsilons differ); None where none does."""
    eps = {r.eval["epsilon_eval"].get("epsilon") for r in runs if epsilon_mean(r) is not None}
    if not eps:
        return None
    return f"epsilon {next(iter(eps)):g}" if len(eps) == 1 and None not in eps else "epsilon-greedy"


def _verdicts_by_claim(runs: list[Run], measure: Callable, baselines: list[RandomBaseline]) -> dict:
    """(env, "winner > other") -> (verdict or "too few seeds", seeds a side) of the runs' ``measure``."""
    scores = cell_values([r for r in runs if not r.is_sensitivity], measure)
    rows, _ = _judged_claims(scores, with_paper=False, chance=at_chance(scores, baselines))
    n = {(env, f"{w} > {lo}"): f"{len(scores[(env, w)])}/{len(scores[(env, lo)])}"
         for env, w, lo in paper_claims() if (env, w) in scores and (env, lo) in scores}
    return {(r[0], r[1]): (r[-1], n[(r[0], r[1])]) for r in rows}


def editions_section(runs: list[Run], baselines: list[RandomBaseline], previous: list[Run],
                     previous_baselines: list[RandomBaseline], name: str = "second edition") -> list[str]:
    """The paper's orderings as ``previous`` (an earlier edition's runs, judged as its own report judged
    them: every seed it ran) and as ``runs`` judged them, greedy and epsilon-greedy, one row per ordering."""
    before = _verdicts_by_claim(previous, final_mean, previous_baselines)
    now = _verdicts_by_claim(runs, final_mean, baselines)
    label = epsilon_label(runs)
    eps = _verdicts_by_claim(runs, epsilon_mean, baselines) if label else {}
    rows = []
    for env, win, lose in paper_claims():
        key = (env, f"{win} > {lose}")
        if key not in before and key not in now:
            continue
        b, g = before.get(key, ("not run", "-")), now.get(key, ("not run", "-"))
        e = eps.get(key, ("not run", "-"))
        same = "-" if "not run" in (b[0], g[0]) else ("same" if b[0] == g[0] else "changed")
        rows.append([env, key[1], f"{b[0]} ({b[1]})", f"{g[0]} ({g[1]})", *([f"{e[0]}"] if label else []), same])
    if not rows:
        return []

    def resolved(verdicts: dict) -> str:
        judged = [v for v, _ in verdicts.values() if v != "too few seeds"]
        return f"{sum(v in RESOLVED for v in judged)} of {len(judged)}"

    header = ["env", "paper's claim", f"{name} (seeds a side)", "this edition, greedy (seeds a side)",
              *([f"this edition, {label}"] if label else []), "greedy verdict: same or changed"]
    eps_line = f"; {label}: {resolved(eps)}" if label else ""
    return [f"## The {name} beside this one", "",
            f"Each paper ordering's verdict in the {name} (its runs, its seeds, its random baselines: as its own "
            f"report judged it) and in this edition, whose runs are new runs at new configurations (each method at "
            "its tuned config), not more seeds of the earlier ones. Resolved orderings (supported, contradicted, "
            f"tied or both at chance): {name} {resolved(before)}; this edition, greedy {resolved(now)}{eps_line}.",
            "", _table(header, rows), ""]


def comparison_markdown(runs: list[Run], baselines: list[RandomBaseline] | None = None,
                        previous: tuple[list[Run], list[RandomBaseline]] | None = None, staged: bool = True,
                        cut: list[str] = (), status: str = "") -> str:
    """``comparison.md``'s text; ``baselines``: the random-policy baselines (none: no such section);
    ``previous``: an earlier edition's runs and baselines, its verdicts shown beside these (``editions_section``);
    ``staged``: the runs came in stages (``FIRST_SEEDS`` a cell, then more where unresolved: the second edition),
    so the verdicts at the first stage stand beside the final ones; a study that plans every seed from the start
    (the third edition) has no second look to show. Sensitivity runs (``Run.is_sensitivity``) appear only in
    their own, last section. ``cut``: the lines stating the sweeps cut from the plan, shown after the cells;
    ``status``: a line on how much of the plan the runs are (an unfinished edition's verdicts are interim), shown
    under the title."""
    every, runs = runs, [r for r in runs if not r.is_sensitivity]
    scores = cell_values(runs, final_mean)
    ths = thresholds(runs)
    first = cell_values([r for r in runs if r.seed < FIRST_SEEDS], final_mean) if staged else None
    chance, first_chance = at_chance(scores, baselines or []), at_chance(first or {}, baselines or [])
    label = epsilon_label(runs)
    eps_scores = cell_values(runs, epsilon_mean)
    epsilon = (label, eps_scores, at_chance(eps_scores, baselines or [])) if label else None
    parts = _cells_section(scores, runs, status) + ([*cut, ""] if cut else [])
    parts += _claims_section(scores, first, chance, first_chance, epsilon)
    if previous is not None:
        parts += editions_section(runs, baselines or [], previous[0], previous[1])
    parts += _auc_claims_section(runs, staged)
    parts += _threshold_section(runs, ths) + _training_time_section(runs) + _time_to_threshold_section(runs, ths)
    parts += _energy_section(runs) + _random_section(scores, baselines or []) + _greedy_vs_training_section(runs)
    parts += _replay_section(runs) + _sweep_section(runs) + _code_versions_section(runs) + _sensitivity_section(every)
    return "\n".join(parts) + "\n"


def write_comparison(runs_dir: Path, out: Path, previous: Path | None = None, staged: bool = True,
                     cut: list[str] = (), status: str = "") -> Path:
    """``out/comparison.md`` from the runs under ``runs_dir``; ``previous``: an earlier edition's runs
    directory, whose verdicts the report shows beside these; ``staged``, ``cut``, ``status``: as in
    ``comparison_markdown``."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "comparison.md"
    before = (find_runs(previous), find_random(previous)) if previous is not None else None
    path.write_text(comparison_markdown(find_runs(runs_dir), find_random(runs_dir), before, staged, cut, status))
    return path
