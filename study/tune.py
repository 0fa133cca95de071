"""The tuning protocol (``study/tuning/protocol.yaml``), run in parts: every method's open choices
picked by one fixed design, the same number of configurations for every method, on development cells and
seeds that no study edition uses.

Each method's trials are a two-level factorial design over its factors (full, or a regular fraction whose
generated factors the protocol names); each trial runs on every cell and seed of its method. Runs train
as the study's do (``reproduce.py``'s runner: a scratch work dir, checkpoints, resume after a kill) and
their small files are committed under ``--runs`` (default ``study/results/tuning/runs/``). A call
runs what is missing, seed-major, then trial by trial with the methods interleaved (a part cut short
leaves every method with as many trials as the others, to one), until ``--max-hours``; then it writes
``results.md`` (per method and trial: each cell's normalised AUC, the objective, the greedy curve's
late-half spread, the final greedy return; the winner marked once a method's trials are all done) and,
for every method whose trials are all done, ``osfd_torchrl/conf/tuned/<method>.yaml``.

Usage:
    python study/tune.py --max-hours 2        # the next part
    python study/tune.py --report-only        # results.md and osfd_torchrl/conf/tuned/ from the committed trials
    python study/tune.py --list               # every planned run and its command
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reproduce  # noqa: E402 - the study's runner, shared

ROOT = reproduce.ROOT
PROTOCOL = ROOT / "study" / "tuning" / "protocol.yaml"
TUNED = ROOT / "osfd_torchrl" / "conf" / "tuned"  # the package's: +tuned=<method> works from an installed wheel


@dataclass(frozen=True)
class TrialRun:
    """One run of the protocol: a method's trial on a cell and seed (duck-types ``reproduce.PlannedRun``)."""

    sweep: str
    method: str
    trial: int
    cell: str
    seed: int
    settings: tuple[str, ...]  # the method's fixed overrides and the trial's levels
    extra: tuple[str, ...] = ()

    @property
    def overrides(self) -> tuple[str, ...]:
        return (*self.settings, self.cell, f"seed={self.seed}")

    @property
    def name(self) -> str:
        return f"method={self.method},trial={self.trial},{self.cell},seed={self.seed}"

    @property
    def command(self) -> str:
        return " ".join([reproduce.TRAIN, reproduce.SEARCH_PATH, f"+reproduce={self.sweep}", *self.overrides,
                         *self.extra])

    @property
    def legacy_command(self) -> str:
        return " ".join([reproduce.TRAIN, f"+reproduce={self.sweep}", *self.overrides, *self.extra])


class ProtocolError(SystemExit):
    pass


def load_protocol(path: Path = PROTOCOL) -> dict:
    """The protocol, checked: every factor has two levels, every method names known factors and a sweep
    config, and the methods of one budget (the DQN family, PPO) have as many trials as each other."""
    try:
        p = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ProtocolError(f"error: {path}: cannot read it as YAML ({e})") from None
    need = {"cells", "seeds", "bounds", "levels", "methods"}
    if not isinstance(p, dict) or not need <= set(p):
        raise ProtocolError(f"error: {path}: expected the keys {sorted(need)}")
    for name, levels in p["levels"].items():
        if not (isinstance(levels, list) and len(levels) == 2 and all(isinstance(v, str) for v in levels)):
            raise ProtocolError(f"error: {path}: levels.{name} must be two override strings, got {levels!r}")
    sizes: dict[str, set[int]] = {}
    for m, spec in p["methods"].items():
        for key in ("sweep", "cells", "fixed", "factors"):
            if key not in spec:
                raise ProtocolError(f"error: {path}: methods.{m} has no {key}")
        if not (reproduce.STUDY_CONF / "reproduce" / f"{spec['sweep']}.yaml").exists():
            raise ProtocolError(f"error: {path}: methods.{m}.sweep={spec['sweep']}: no study/conf/reproduce/"
                                f"{spec['sweep']}.yaml")
        if spec["cells"] not in p["cells"]:
            raise ProtocolError(f"error: {path}: methods.{m}.cells={spec['cells']}: not one of {sorted(p['cells'])}")
        generated = spec.get("generated") or {}
        for f in [*spec["factors"], *generated, *(g for gs in generated.values() for g in gs)]:
            if f not in p["levels"]:
                raise ProtocolError(f"error: {path}: methods.{m}: unknown factor {f!r} (levels: "
                                    f"{', '.join(p['levels'])})")
        for f, gens in generated.items():
            if not set(gens) <= set(spec["factors"]):
                raise ProtocolError(f"error: {path}: methods.{m}.generated.{f}: generators must be base factors")
        sizes.setdefault(spec["cells"], set()).add(2 ** len(spec["factors"]))
    for cells, n in sizes.items():
        if len(n) != 1:
            raise ProtocolError(f"error: {path}: the methods on the {cells} cells have unequal trial counts "
                                f"{sorted(n)}")
    for cells in p["cells"].values():
        missing = [c for c in cells if c not in p["bounds"]]
        if missing:
            raise ProtocolError(f"error: {path}: no bounds for {missing}")
    return p


def design(protocol: dict, method: str) -> list[dict[str, int]]:
    """The method's trials in standard order (the first factor alternates fastest): per trial, each factor's
    level (0 = "-", the library's default; 1 = "+"); a generated factor is "+" where an odd number of its
    generators are (a regular fraction whose trial 0 is every factor at "-")."""
    spec = protocol["methods"][method]
    base = spec["factors"]
    trials = []
    for k in range(2 ** len(base)):
        levels = {f: (k >> i) & 1 for i, f in enumerate(base)}
        for f, gens in (spec.get("generated") or {}).items():
            levels[f] = sum(levels[g] for g in gens) % 2
        trials.append(levels)
    return trials


def trial_settings(protocol: dict, method: str, levels: dict[str, int]) -> tuple[str, ...]:
    spec = protocol["methods"][method]
    chosen = [o for f, lv in levels.items() for o in protocol["levels"][f][lv].split()]
    return (*spec["fixed"], *chosen)


def plan(protocol: dict, extra: tuple[str, ...] = ()) -> list[TrialRun]:
    """Every run: seed-major, then trial, then method (interleaved), then cell."""
    methods = list(protocol["methods"])
    designs = {m: design(protocol, m) for m in methods}
    runs = []
    for seed in protocol["seeds"]:
        for k in range(max(len(d) for d in designs.values())):
            for m in methods:
                if k >= len(designs[m]):
                    continue
                spec = protocol["methods"][m]
                settings = trial_settings(protocol, m, designs[m][k])
                runs += [TrialRun(spec["sweep"], m, k, cell, seed, settings, extra)
                         for cell in protocol["cells"][spec["cells"]]]
    return runs


# ------------------------------------------------------------------ results
def _curve(path: Path) -> list[dict[str, float]]:
    with open(path) as f:
        return [{k: float(v) for k, v in row.items() if v not in ("", None)} for row in csv.DictReader(f)]


def run_scores(run: TrialRun, runs_dir: Path, bounds: dict[str, list[float]]) -> dict[str, float] | None:
    """Normalised AUC, late-half spread and final return of one finished run (None where not finished)."""
    import json

    from osfd_torchrl.report.efficiency import auc

    path = runs_dir / run.sweep / run.name
    if not (path / "eval.json").exists() or not (path / "eval_curve.csv").exists():
        return None
    curve = _curve(path / "eval_curve.csv")
    lo, hi = bounds[run.cell]
    norm = lambda v: (v - lo) / (hi - lo)  # noqa: E731
    area = auc(curve)
    if area is None:
        return None
    last = curve[-1]["frames"]
    late = [row["mean"] for row in curve if row["frames"] >= last / 2]
    final = json.loads((path / "eval.json").read_text())["mean"]
    # flips: how often the greedy curve crosses the cell's midpoint from one point to the next (a policy
    # that learns and keeps it crosses once; one that churns, every few points)
    above = [norm(row["mean"]) > 0.5 for row in curve]
    flips = sum(a != b for a, b in zip(above, above[1:]))
    return {"auc": norm(area), "spread": float(np.std(late)) / (hi - lo), "final": norm(final), "flips": flips}


def summarize(protocol: dict, runs_dir: Path) -> tuple[str, dict[str, int]]:
    """``results.md`` and each complete method's winning trial."""
    bounds = protocol["bounds"]
    planned = plan(protocol)
    lines = ["# Tuning results", "", "Written by `python study/tune.py` from the committed trials under "
             f"`{reproduce._shown(runs_dir)}`; the protocol: `study/tuning/protocol.yaml`. Objective: the mean "
             "normalised AUC of the greedy evaluation return over the method's cells and seeds (higher is better); "
             "spread: the std of the greedy curve over the last half of training, normalised alike (lower is "
             "steadier); flips: how often the greedy curve crosses the normalised midpoint 0.5 between "
             "consecutive points, mean per run (churn); final: the final greedy return, normalised alike, mean "
             "over cells and seeds. "
             "The winner (**bold**) is marked once "
             "every run of its method is done.", ""]
    winners, winner_rows = {}, []
    for m, spec in protocol["methods"].items():
        cells = protocol["cells"][spec["cells"]]
        trials = design(protocol, m)
        rows, objective, run_aucs = [], {}, {}
        done_all = True
        for k, levels in enumerate(trials):
            mine = [r for r in planned if r.method == m and r.trial == k]
            scores = {r: run_scores(r, runs_dir, bounds) for r in mine}
            done = [r for r, s in scores.items() if s is not None]
            done_all &= len(done) == len(mine)
            per_cell = []
            for c in cells:
                vals = [scores[r]["auc"] for r in done if r.cell == c]
                per_cell.append(f"{np.mean(vals):+.3f}" if vals else "-")
            aucs = run_aucs[k] = [scores[r]["auc"] for r in done]
            spread = [scores[r]["spread"] for r in done]
            finals = [scores[r]["final"] for r in done]
            flips = [scores[r]["flips"] for r in done]
            if len(done) == len(mine):
                objective[k] = (round(float(np.mean(aucs)), 3), -float(np.mean(spread)), -k)
            plus = [f for f, lv in levels.items() if lv] or ["(all -: the defaults)"]
            rows.append([str(k), ", ".join(plus), *per_cell, f"{np.mean(aucs):+.3f}" if aucs else "-",
                         f"{np.mean(spread):.3f}" if spread else "-", f"{np.mean(flips):.1f}" if flips else "-",
                         f"{np.mean(finals):+.3f}" if finals else "-", f"{len(done)}/{len(mine)}"])
        if done_all and objective:
            winners[m] = k_best = max(objective, key=objective.get)
            changed = [o for f, lv in trials[k_best].items() if lv for o in protocol["levels"][f][1].split()]
            winner_rows.append([m, str(k_best), " ".join(f"`{o}`" for o in changed) or "(the defaults)",
                                f"{objective[k_best][0]:+.3f} / {objective[0][0]:+.3f}",
                                f"{-objective[k_best][1]:.3f} / {-objective[0][1]:.3f}"])
            rows[k_best] = [f"**{v}**" for v in rows[k_best]]
        generated = spec.get("generated") or {}
        gen_text = "; generated (odd parity of): " + ", ".join(f"{f} <- {', '.join(g)}" for f, g in generated.items())
        header = ["trial", "factors at +", *(f"{c} AUC" for c in cells), "objective", "spread", "flips", "final",
                  "runs"]
        lines += [f"## {m}", "", f"Factors: {', '.join(spec['factors'])}" + (gen_text if generated else "")
                  + f". Fixed: `{' '.join(spec['fixed'])}`.", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows] + [""]
        if done_all and objective:
            lines += [main_effects(trials, run_aucs, generated), ""]
    if winner_rows:
        header = ["method", "winner (trial)", "its settings other than the defaults (trial 0)",
                  "objective: winner / defaults", "spread: winner / defaults"]
        lines += ["## Winners", "", "Each complete method's winner, as `osfd_torchrl/conf/tuned/<method>.yaml` "
                  "(`+tuned=<method>`), beside its trial 0 (the library's defaults).", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in winner_rows] + [""]
    lines += ["## Normalisation", "", "| cell | low | high | random policy (normalised) |", "|---|---|---|---|"]
    for c, (lo, hi) in bounds.items():
        rnd = protocol.get("random", {}).get(c)
        lines.append(f"| {c} | {lo:g} | {hi:g} | {(rnd - lo) / (hi - lo):+.3f} |" if rnd is not None
                     else f"| {c} | {lo:g} | {hi:g} | - |")
    return "\n".join(lines) + "\n", winners


def main_effects(trials: list[dict[str, int]], run_aucs: dict[int, list[float]], generated: dict) -> str:
    """A sentence: each factor's main effect on the normalised AUC (the mean over the runs of the trials at
    "+" minus the mean over those at "-": the design is balanced, so each level holds every cell and seed
    equally) with its 95% Welch interval over runs; in a fraction, a main effect is aliased with
    interactions of its generators (named). Then the factors whose effect stays above 0 under Holm's
    correction over the method's factors (the study's rule for claims): the library's defaults move only there."""
    from osfd_torchrl.report.stats import holm, welch_contrast

    parts, effects = [], []
    for f in trials[0]:
        plus = [a for k, lv in enumerate(trials) if lv[f] for a in run_aucs[k]]
        minus = [a for k, lv in enumerate(trials) if not lv[f] for a in run_aucs[k]]
        c = welch_contrast([plus, minus], (1, -1))
        effects.append((f, c))
        point, low, high = (round(v, 3) + 0.0 for v in (c.point, c.lo, c.hi))  # + 0.0: no "-0.000"
        parts.append(f"{f} {point:+.3f} [{low:+.3f}, {high:+.3f}] (p {c.p:.3f})")
    held = [f for (f, c), r in zip(effects, holm([c.p for _, c in effects])) if r and c.point > 0]
    verdict = (f" Above 0 under Holm's correction over the {len(effects)} factors: "
               + (", ".join(held) if held else "none") + ".")
    alias = (" In this fraction each generated factor's effect is also its generators' interaction ("
             + "; ".join(f"{f} = {' x '.join(g)}" for f, g in generated.items()) + "), and the base factors' "
             "effects carry two-factor interactions of the others: a screening, not a proof.") if generated else ""
    return ("Main effects on the normalised AUC (+ minus -, over the runs at each level, 95% Welch interval): "
            + ", ".join(parts) + "." + alias + verdict)


def tuned_config(protocol: dict, method: str, trial: int) -> str:
    """``osfd_torchrl/conf/tuned/<method>.yaml``: the winning trial as a global config (``+tuned=<method>``)."""
    settings = trial_settings(protocol, method, design(protocol, method)[trial])
    groups = [s for s in settings if "." not in s.split("=", 1)[0]]
    values: dict = {}
    for s in settings:
        key, value = s.split("=", 1)
        if "." not in key:
            continue
        node = values
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    head = ["# @package _global_",
            f"# {method}: trial {trial} of study/tuning/protocol.yaml, the tuning's winner",
            "# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.",
            "defaults:"] + [f"  - override /{g.split('=')[0]}: {g.split('=')[1]}" for g in groups]
    return "\n".join(head) + "\n" + yaml.safe_dump(values, sort_keys=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", default=str(ROOT / "study" / "results" / "tuning" / "runs"))
    parser.add_argument("--work", default=str(ROOT / "multirun" / "tuning"), help="runs train here")
    parser.add_argument("--out", default=str(ROOT / "study" / "results" / "tuning"))
    parser.add_argument("--protocol", default=str(PROTOCOL))
    parser.add_argument("--tuned", default=str(TUNED), help="where the winners' configs are written")
    parser.add_argument("--where", default="", help="only runs with these overrides, e.g. model=osfd")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--max-hours", type=float, default=None)
    parser.add_argument("--launcher", default="local")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--list", action="store_true", help="print every planned run's command and stop")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        raise SystemExit(f"error: --jobs must be >= 1, got {args.jobs}")
    if args.max_hours is not None and args.max_hours <= 0:
        raise SystemExit(f"error: --max-hours must be > 0, got {args.max_hours}")
    protocol = load_protocol(Path(args.protocol))
    planned = plan(protocol)
    if args.list:
        for r in planned:
            print(r.command)
        return
    runs_dir = Path(args.runs)
    if not args.report_only:
        where = reproduce.select(planned, args.where)
        todo = [r for r in where if not reproduce.is_done(r, runs_dir)]
        print(f"[tune] {len(where) - len(todo)} of {len(where)} runs done; {len(todo)} to run", flush=True)
        left = reproduce.run_all(todo, args, runs_dir)
        if left:
            print(f"[tune] --max-hours {args.max_hours} reached: {len(left)} runs left for the next part", flush=True)
    text, winners = summarize(protocol, runs_dir)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.md").write_text(text)
    tuned = Path(args.tuned)
    for m, k in winners.items():
        tuned.mkdir(parents=True, exist_ok=True)
        (tuned / f"{m}.yaml").write_text(tuned_config(protocol, m, k))
    print(f"[tune] {out / 'results.md'}; winners: " + (", ".join(f"{m}: trial {k}" for m, k in winners.items())
                                                      or "none yet (a method's trials are not all done)"))


if __name__ == "__main__":
    main()
