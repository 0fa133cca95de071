"""Build the report: ``python -m osfd_torchrl.report RUN_OR_SWEEP_DIR [--out DIR]``.

Writes ``report.md``, PNG figures and, where runs have episode videos, one GIF per cell (``videos/``)
into ``DIR`` (default ``<RUN_OR_SWEEP_DIR>/report``). Runs that
have not finished (no ``eval.json``: still going, or crashed) are counted and flagged in the tables,
never averaged in. A run with an unreadable file (a torn or non-numeric metrics line, bad JSON) is left
out, named with its file and line under "Skipped runs" and on stderr; the report covers the rest. Two
runs of one cell with the same seed stop the report (they would count as two seeds). Runs with an
``eval_curve.csv`` add a "Sample efficiency" section (``efficiency``: AUC, frames and seconds to a
threshold) and the evaluation-curve figures; without one (first-edition runs) the section says so.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

from .collect import ReportError, Run, Skipped, scan_runs
from .efficiency import efficiency_section
from .plots import curves, leak_trace_plot, membrane_plot, membrane_training_plot, sweep_plot
from .tables import energy_table, grouped, leak_table, results_table, tau_ablation_table


def write_report(root: Path, out: Path, skipped: list[Skipped] | None = None) -> Path:
    """``skipped``, when given, receives the runs left out (unreadable files)."""
    runs, left_out = scan_runs(root)
    if skipped is not None:
        skipped.extend(left_out)
    out.mkdir(parents=True, exist_ok=True)
    unfinished = [r for r in runs if not r.finished]
    parts = [f"# Report: {root}", "",
             f"{len(runs)} runs, {len(runs) - len(unfinished)} finished"
             + (f"; not finished (running or crashed): {', '.join(str(r.path) for r in unfinished)}"
                if unfinished else "") + (f"; {len(left_out)} skipped (unreadable, see below)" if left_out else "")
             + ".", "",
             "## Final evaluation", "",
             "Per run: the mean return of the final policy's deterministic evaluation episodes; here the "
             "mean ± std over seeds and the interquartile mean with a 95% stratified-bootstrap interval "
             "(rliable).", "", results_table(runs), ""]
    tau = tau_ablation_table(runs)
    if tau:
        parts += ["## Leak ablation (fixed tau vs adaptive)", "", tau, ""]
    leak = leak_table(runs)
    if leak:
        parts += ["## Leak and firing in the final evaluation", "", "Per LIF layer over every step of the "
                  "evaluation episodes (each replayed from the state it acted in): a leak that adapts has a wide "
                  "5-95% spread; a fixed one has none.", "", leak, ""]
    parts += efficiency_section(runs)
    parts += ["## Energy per decision (evaluation episodes)", "", energy_table(runs), ""]
    if left_out:
        parts += ["## Skipped runs", "", "Left out of every table and figure: a file of theirs cannot be read.", ""]
        parts += [f"- `{s.path}`: {s.reason}" for s in left_out] + [""]
    finished = [r for r in runs if r.finished]  # evaluation curves: as the sample-efficiency tables count them
    figures = [("learning_curves.png", "Learning curves", curves(runs, "return_mean", out / "learning_curves.png",
                                                                  "episode return")),
               ("success_curves.png", "Success rate", curves(runs, "success_rate", out / "success_curves.png",
                                                             "success rate")),
               ("entropy_curves.png", "Policy entropy (PPO: the policy's; DQN: softmax of Q)",
                curves(runs, "entropy", out / "entropy_curves.png", "entropy")),
               ("eval_curves.png", "Evaluation curves (the greedy policy during training, eval_curve.csv)",
                curves(finished, "mean", out / "eval_curves.png", "evaluation return", rows=lambda r: r.curve)),
               ("eval_success_curves.png", "Evaluation success rate (maze, eval_curve.csv)",
                curves(finished, "success_rate", out / "eval_success_curves.png", "evaluation success rate",
                       rows=lambda r: r.curve)),
               ("radius_sweep.png", "Observation radius sweep (final return; AUC where runs have curves)",
                sweep_plot(runs, "radius", out / "radius_sweep.png")),
               ("noise_sweep.png", "Observation noise sweep (final return; AUC where runs have curves)",
                sweep_plot(runs, "noise", out / "noise_sweep.png")),
               ("leak_traces.png", "Leak tau and firing rate per LIF layer over an evaluation episode",
                leak_trace_plot(finished, out / "leak_traces.png")),
               ("membranes.png", "Membrane potentials during evaluation", membrane_plot(runs, out / "membranes.png")),
               ("membranes_training.png", "Membrane potentials during training",
                membrane_training_plot(runs, out / "membranes_training.png"))]
    parts += ["## Figures", ""] + [f"### {title}\n\n![{title}]({name})\n" for name, title, made in figures if made]
    episodes = episode_table(runs, out)
    if episodes:
        parts += ["## Episodes", "", "One evaluation episode of the final policy per cell (its first seed with a "
                  "video: `eval.video=true` in training, or `python -m osfd_torchrl.evaluate RUN --video`).", "",
                  episodes, ""]
    parts += ["## Re-running a cell", "", "Every run directory holds its resolved `config.yaml`; `run.json` "
              "records the package commit and the command that re-runs it alone:", ""]
    for r in runs:
        info = r.info or {}
        cmd = info.get("command") or "(no run.json)"
        parts.append(f"- `{r.env}` / `{r.method}` / seed {r.seed} (commit {info.get('commit', '?')}): `{cmd}`")
    parts.append("")
    commit = _git_commit()
    if commit:
        parts.append(f"Report written at commit {commit}.")
    path = out / "report.md"
    path.write_text("\n".join(parts) + "\n")
    return path


def run_gif(run_dir: Path) -> Path | None:
    """The run's first episode GIF: from its final evaluation (``videos/``), else from ``evaluate/``."""
    for pattern in ("videos/episode_*.gif", "evaluate/*/episode_*.gif"):
        found = sorted(Path(run_dir).glob(pattern))
        if found:
            return found[0]
    return None


def episode_table(runs: list[Run], out: Path) -> str | None:
    """A table with one GIF per cell (env, method), copied into ``out/videos/``; None where no run has one."""
    rows = []
    for (env, method), group in grouped(runs).items():
        for r in sorted(group, key=lambda r: r.seed):
            gif = run_gif(r.path)
            if gif is None:
                continue
            name = re.sub(r"[^\w.=+-]+", "_", f"{env}__{method}") + ".gif"
            (out / "videos").mkdir(exist_ok=True)
            shutil.copyfile(gif, out / "videos" / name)
            source = gif.relative_to(r.path)
            rows.append(f"| {env} | {method} | seed {r.seed}, `{source}` | ![{env} / {method}](videos/{name}) |")
            break
    if not rows:
        return None
    return "\n".join(["| env | method | episode | video |", "|---|---|---|---|", *rows])


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m osfd_torchrl.report", description=__doc__)
    parser.add_argument("root", type=Path, help="a run directory or a sweep directory")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default: ROOT/report)")
    args = parser.parse_args(argv)
    skipped: list[Skipped] = []
    try:
        path = write_report(args.root, args.out or args.root / "report", skipped)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for s in skipped:
        print(f"warning: run skipped: {s.reason}", file=sys.stderr)
    print(f"wrote {path}")
    return 0


