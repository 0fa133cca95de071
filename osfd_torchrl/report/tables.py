"""Markdown tables: final evaluation (mean ± std and IQM with a 95% bootstrap interval), energy, tau ablation."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable

import numpy as np

from .collect import Run


def grouped(runs: list[Run]) -> dict[tuple[str, str], list[Run]]:
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in runs:
        groups[(r.env, r.method)].append(r)
    return dict(sorted(groups.items()))


def cell_values(runs: list[Run], value: Callable[[Run], float | None]) -> dict[tuple[str, str], list[float]]:
    """Per cell (env, method), ``value(run)`` of each run that has one (``None``: the run has none)."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in runs:
        v = value(r)
        if v is not None:
            out[(r.env, r.method)].append(float(v))
    return dict(out)


def final_mean(run: Run) -> float | None:
    """The final evaluation's mean return; None while the run has not finished."""
    return float(run.eval["mean"]) if run.finished else None


def epsilon_mean(run: Run) -> float | None:
    """The final epsilon-greedy evaluation's mean return (eval.json's ``epsilon_eval``, written with
    ``eval.epsilon_episodes`` > 0); None where the run has none."""
    eps = run.eval.get("epsilon_eval") if run.finished else None
    return float(eps["mean"]) if isinstance(eps, dict) and "mean" in eps else None


def setting(env: dict, key: str) -> str:
    """``env.<key>`` as a label: noise absent is 0, radius absent (null) the full map."""
    if key == "noise":
        return f"{float(env.get('noise') or 0):g}"
    return "full" if env.get(key) is None else f"{env[key]:g}"


def sweep_cells(runs: list[Run], key: str, fixed: str, value: Callable[[Run], float | None]
                ) -> dict[tuple[str, str], dict[float, dict[str, list[float]]]]:
    """Per (env base, ``env.<fixed>`` as ``setting`` labels it) the values of each method at each
    ``env.<key>`` (radius or noise), only where ``key`` takes two or more values."""
    cells: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in runs:
        env, v = r.config["env"], value(r)
        if v is not None and env.get(key) is not None:
            cells[(r.env_base, setting(env, fixed))][float(env[key])][r.method].append(float(v))
    return {k: {x: dict(m) for x, m in sorted(by_x.items())} for k, by_x in sorted(cells.items()) if len(by_x) > 1}


def fmt_value(m: float, s: float | None = None) -> str:
    """A mean (and std): three decimals for small values, two for large ones (Pac-Man scores)."""
    digits = 3 if abs(m) < 10 else 2
    return f"{m:.{digits}f}" + (f" ± {s:.{digits}f}" if s is not None else "")


def _status(group: list[Run]) -> str:
    done = sum(r.finished for r in group)
    return "" if done == len(group) else f" [{done}/{len(group)} finished]"


def mean_std(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    return float(arr.mean()), float(arr.std())  # population std over seeds


def iqm_ci(values: list[float], reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Interquartile mean and its 95% stratified-bootstrap interval (rliable)."""
    from rliable import library as rly
    from rliable import metrics

    np.random.seed(seed)  # rliable bootstraps with numpy's global generator
    scores = {"m": np.asarray(values, dtype=float).reshape(-1, 1)}
    point, ci = rly.get_interval_estimates(scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps)
    return float(point["m"][0]), float(ci["m"][0][0]), float(ci["m"][1][0])


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def results_table(runs: list[Run]) -> str:
    rows = []
    for (env, method), group in grouped(runs).items():
        done = [r for r in group if r.finished]
        if not done:
            rows.append([env, method, "no finished run" + _status(group), "", "", ""])
            continue
        m, s = mean_std([r.eval["mean"] for r in done])
        iqm, lo, hi = iqm_ci([r.eval["mean"] for r in done])
        succ = [r.eval["success_rate"] for r in done if "success_rate" in r.eval]
        succ_txt = f"{np.mean(succ):.1%} ± {np.std(succ):.1%}" if succ else ""
        rows.append([env, method, f"{m:.3f} ± {s:.3f}{_status(group)}", f"{iqm:.3f} [{lo:.3f}, {hi:.3f}]",
                     succ_txt, str(len(done))])
    return _table(["env", "method", "return mean ± std over seeds", "IQM [95% CI]", "success rate", "seeds"], rows)


def energy_table(runs: list[Run]) -> str:
    rows = []
    for (env, method), group in grouped(runs).items():
        done = [r for r in group if r.finished and "energy" in r.eval]
        if not done:
            continue
        e = [r.eval["energy"] for r in done]
        measured = np.mean([x["energy_pj_per_decision"] for x in e]) * 1e-6
        assumed = np.mean([x["energy_15pct_pj_per_decision"] for x in e]) * 1e-6
        layers = sorted({k for x in e for k in x.get("neurons", {})})
        rates = ", ".join(f"{np.mean([x['neurons'][k]['firing_rate'] for x in e if k in x['neurons']]):.1%}"
                          for k in layers)
        dead = ", ".join(f"{np.mean([x['neurons'][k]['mortality'] for x in e if k in x['neurons']]):.1%}"
                         for k in layers)
        rows.append([env, method, f"{measured:.4f}", f"{assumed:.4f}",
                     f"{np.mean([x['macs_per_decision'] for x in e]):.0f}",
                     f"{np.mean([x['acs_per_decision'] for x in e]):.0f}", rates or "-", dead or "-"])
    return _table(["env", "method", "energy µJ/decision (measured)", "µJ (15% assumption)", "MACs", "ACs",
                   "firing rate per layer", "never fired per layer"], rows)


def tau_ablation_table(runs: list[Run]) -> str | None:
    """Fixed tau 0.1 / 0.5 / 0.9 against adaptive, per env and algorithm, where the runs contain them."""
    cells: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        fam = r.config["model"]["family"]
        if not r.finished or fam not in ("osfd", "osfd_fixed"):
            continue
        if r.is_sensitivity:
            continue  # another leak (a sensitivity run): not the adaptive column
        col = "adaptive" if fam == "osfd" else f"tau={r.config['model'].get('tau')}"
        cells[(r.env, r.config["algo"]["name"])][col].append(r.eval["mean"])
    cells = {k: v for k, v in cells.items() if len(v) > 1}
    if not cells:
        return None
    cols = sorted({c for v in cells.values() for c in v}, key=lambda c: (c == "adaptive", c))
    rows = []
    for (env, algo), v in sorted(cells.items()):
        rows.append([env, algo] + [("{:.3f} ± {:.3f}".format(*mean_std(v[c])) if c in v else "") for c in cols])
    return _table(["env", "algo", *cols], rows)


def leak_table(runs: list[Run]) -> str | None:
    """Per cell and LIF layer of the final evaluation (``eval.json``'s ``layers``), means over seeds: tau's
    5%, 50% and 95% quantiles, its 5-95% spread, and the firing rate; None where no run recorded them."""
    rows = []
    for (env, method), group in grouped(runs).items():
        per_layer: dict[str, list[dict]] = defaultdict(list)
        for r in group:
            for core, layers in ((r.eval or {}).get("layers") or {}).items():
                for layer, v in layers.items():
                    per_layer[f"{core} {layer}"].append(v)
        for layer, vs in sorted(per_layer.items()):
            q = [v["tau_quantiles"] for v in vs if "tau_quantiles" in v]
            rates = [v["rate_mean"] for v in vs if "rate_mean" in v]
            taus = ["-"] * 4
            if q:
                m = {k: float(np.mean([x[k] for x in q])) for k in ("q05", "q50", "q95")}
                taus = [f"{m[k]:.2f}" for k in ("q05", "q50", "q95")] + [f"{m['q95'] - m['q05']:.2f}"]
            rows.append([env, method, layer, *taus, f"{np.mean(rates):.3f}" if rates else "-", str(len(vs))])
    if not rows:
        return None
    return _table(["env", "method", "layer", "tau 5%", "tau 50%", "tau 95%", "tau 5-95% spread", "firing rate",
                   "seeds"], rows)
