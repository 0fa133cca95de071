"""Figures: learning, entropy and evaluation curves (mean with a std band over seeds), radius/noise sweeps
(final return and AUC, std bands), membranes."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from .collect import Run
from .efficiency import run_auc
from .tables import final_mean, grouped, sweep_cells


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path) -> bool:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def _grid(plt, n: int, width: float, height: float, cols: int = 4):
    """A figure with ``n`` panels in rows of at most ``cols``; returns it and the ``n`` axes in order."""
    cols = min(n, cols)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


ABLATION_FAMILIES = ("osfd_fixed", "qann")  # OSFD with a part taken away: the fixed leak, no carried membrane
MAX_CURVES = 4  # a panel with more curves than this is split into methods and ablations


def _family(group: list[Run]) -> str:
    return str(group[0].config["model"]["family"])


def curve_panels(methods: dict[str, list[Run]], env: str) -> list[tuple[str, dict[str, list[Run]], set[str]]]:
    """``(title, curves, references)`` panels for one env: one panel, or, with more than ``MAX_CURVES``
    curves and both kinds present, the methods and the ablations (``ABLATION_FAMILIES``) apart, the
    ablations drawn against the full OSFD curves (``references``, dashed)."""
    ablations = {m: g for m, g in methods.items() if _family(g) in ABLATION_FAMILIES}
    mains = {m: g for m, g in methods.items() if m not in ablations}
    if len(methods) <= MAX_CURVES or not ablations or not mains:
        return [(env, methods, set())]
    refs = {m: g for m, g in mains.items() if _family(g) == "osfd" and not g[0].is_sensitivity}  # the default only
    return [(f"{env}: methods", mains, set()), (f"{env}: ablations", {**ablations, **refs}, set(refs))]


def curves(runs: list[Run], column: str, path: Path, ylabel: str,
           rows: Callable[[Run], list[dict[str, float]]] = lambda r: r.metrics) -> bool:
    """One panel per env (two where it holds more than four curves: methods, ablations); per method the
    mean over seeds of ``column`` against frames, std shaded, each curve named in the legend. ``rows``
    gives a run's table (default ``metrics.csv``; ``lambda r: r.curve`` for ``eval_curve.csv``)."""
    by_env: dict[str, dict[str, list[Run]]] = defaultdict(dict)
    for (env, method), group in grouped(runs).items():
        if any(any(column in row for row in rows(r)) for r in group):
            by_env[env][method] = group
    if not by_env:
        return False
    panels = [panel for env, methods in sorted(by_env.items()) for panel in curve_panels(methods, env)]
    plt = _plt()
    fig, axes = _grid(plt, len(panels), 5, 3.5)
    for ax, (title, methods, refs) in zip(axes, panels):
        for method, group in sorted(methods.items()):
            series = [[(row["frames"], row[column]) for row in rows(r) if column in row] for r in group]
            series = [s for s in series if s]
            grid = np.array(sorted({f for s in series for f, _ in s}))
            ys = np.array([np.interp(grid, *zip(*s)) for s in series])
            mean, std = ys.mean(0), ys.std(0)
            marker = "o" if len(grid) < 4 else None  # a run with one or two logged points still shows
            style = {"color": "black", "ls": "--"} if method in refs else {}
            label = f"{method} (n={len(series)})" + (", reference" if method in refs else "")
            line, = ax.plot(grid, mean, marker=marker, label=label, **style)
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2 if method not in refs else 0.08,
                            color=line.get_color())
        ax.set_title(title)
        ax.set_xlabel("frames")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    return _save(plt, fig, path)


def sweep_plot(runs: list[Run], key: str, path: Path) -> bool:
    """Against ``env.<key>`` (radius or noise), per base env (one column each) and method: the final return
    and, where runs have evaluation curves, a second row with the AUC; mean over seeds, std shaded."""
    fixed = "noise" if key == "radius" else "radius"
    measures = [(sweep_cells(runs, key, fixed, m), ylabel)
                for m, ylabel in ((final_mean, "final return"), (run_auc, "AUC of the evaluation return"))]
    measures = [(cells, ylabel) for cells, ylabel in measures if cells]
    if not measures:
        return False
    panels = sorted(measures[0][0])  # the final return's: every run with an AUC has one
    plt = _plt()
    fig, axes = plt.subplots(len(measures), len(panels), figsize=(5 * len(panels), 3.5 * len(measures)),
                             squeeze=False)
    for row, (cells, ylabel) in zip(axes, measures):
        for ax, panel in zip(row, panels):
            _sweep_panel(ax, cells.get(panel, {}))
            base, other = panel
            ax.set_title(f"{base} ({fixed}={other})", fontsize=9)
            ax.set_xlabel(key)
            ax.set_ylabel(ylabel)
    return _save(plt, fig, path)


def _sweep_panel(ax, by_x: dict[float, dict[str, list[float]]]) -> None:
    """One line per method over the settings it was run at: the seed mean, ± std shaded."""
    for method in sorted({m for methods in by_x.values() for m in methods}):
        xs = [x for x, methods in by_x.items() if methods.get(method)]
        mean = np.array([np.mean(by_x[x][method]) for x in xs])
        std = np.array([np.std(by_x[x][method]) for x in xs])
        ns = sorted({len(by_x[x][method]) for x in xs})
        seeds = f"n={ns[0]}" if len(ns) == 1 else f"n={ns[0]}-{ns[-1]}"
        line, = ax.plot(xs, mean, marker="o", label=f"{method} ({seeds})")
        ax.fill_between(xs, mean - std, mean + std, alpha=0.2, color=line.get_color())
    if by_x:
        ax.legend(fontsize=7)


def _histogram_panels(panels: dict[str, dict[str, torch.Tensor]], path: Path, xlabel: str) -> bool:
    """One panel per entry, one step histogram per labelled sample, over the samples' 1-99% range."""
    panels = {name: {k: v for k, v in hists.items() if v.numel()} for name, hists in panels.items()}
    panels = {name: hists for name, hists in panels.items() if hists}  # runs too short to have samples
    if not panels:
        return False
    plt = _plt()
    fig, axes = _grid(plt, len(panels), 5, 3.2)
    for ax, (name, hists) in zip(axes, sorted(panels.items())):
        allv = torch.cat(list(hists.values()))
        lo, hi = torch.quantile(allv, 0.01).item(), torch.quantile(allv, 0.99).item()
        for label, v in hists.items():
            ax.hist(v.numpy(), bins=50, range=(lo, hi), histtype="step", density=True, label=label)
        ax.axvline(1.0, color="grey", lw=0.8, ls="--")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.legend(fontsize=6)
    return _save(plt, fig, path)


def membrane_training_plot(runs: list[Run], path: Path) -> bool:
    """Membrane distributions per layer at the first, middle and last logged points of training (seed 0)."""
    panels: dict[str, dict[str, torch.Tensor]] = {}
    for r in runs:
        f = r.path / "membranes_training.pt"
        name = f"{r.method} / {r.env} (first seed)"
        if f.exists() and name not in panels:
            snaps = torch.load(f, weights_only=True)
            panels[name] = {f"{layer} @ {frames}": v for frames, layers in sorted(snaps.items())
                            for layer, v in sorted(layers.items())}
    return _histogram_panels(panels, path, "residual membrane potential (threshold 1; 1-99% range)")


def membrane_plot(runs: list[Run], path: Path) -> bool:
    """Histograms of the membrane potentials sampled during each method's evaluation (all seeds)."""
    samples: dict[str, dict[str, list[torch.Tensor]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        f = r.path / "membranes.pt"
        if f.exists():
            for layer, v in torch.load(f, weights_only=True).items():
                samples[f"{r.method} / {r.env}"][layer].append(v)
    panels = {name: {layer: torch.cat(vs) for layer, vs in sorted(layers.items())} for name, layers in samples.items()}
    return _histogram_panels(panels, path, "residual membrane potential (threshold 1; 1-99% range)")


def leak_trace_plot(runs: list[Run], path: Path) -> bool:
    """Per method and env (first seed with an evaluation that recorded it), tau and the firing rate of each
    LIF layer over the first evaluation episode (``eval.json``'s ``layers``: ``trace_tau``, ``trace_rate``):
    a leak that adapts moves with the episode; a fixed one is a flat line."""
    panels: dict[str, dict[str, dict]] = {}
    for r in sorted(runs, key=lambda r: r.seed):
        name = f"{r.method} / {r.env} (seed {r.seed})"
        layers = (r.eval or {}).get("layers")
        if layers and not any(p.startswith(f"{r.method} / {r.env} ") for p in panels):
            panels[name] = {f"{core} {layer}": v for core, per_layer in layers.items()
                            for layer, v in per_layer.items()}
    panels = {k: v for k, v in panels.items() if any("trace_tau" in layer for layer in v.values())}
    if not panels:
        return False
    plt = _plt()
    fig, axes = _grid(plt, len(panels), 5, 3.2)
    for ax, (name, layers) in zip(axes, sorted(panels.items())):
        twin = ax.twinx()
        for label, layer in layers.items():
            if "trace_tau" in layer:
                line, = ax.plot(layer["trace_tau"], lw=1, label=f"{label} tau")
                if "trace_rate" in layer:
                    twin.plot(layer["trace_rate"], lw=0.6, ls=":", color=line.get_color())
        ax.set_ylim(0, 1)
        twin.set_ylim(0, 1)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step of the first evaluation episode")
        ax.set_ylabel("tau (solid)")
        twin.set_ylabel("firing rate (dotted)")
        ax.legend(fontsize=6)
    return _save(plt, fig, path)
