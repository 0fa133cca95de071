"""Refit the event-driven synapse's cost model on the machine at hand and print the crossover.

``synapse_backend="auto"`` picks, per call, the dense product (``at::linear``) or the event-driven sum
of active weight columns by a cost model whose constants were fitted on the development machine
(``osfd_torchrl/spiking/csrc/synapse.cpp``). This script times both paths alone over batches, widths
and firing rates (one thread unless ``--threads``; best of ``--repeats``), fits the model's terms by
non-negative least squares, and prints, for the shipped and the fitted constants: the prediction
error, the firing rate where event-driven stops paying (measured and predicted), and how much slower
the model's choices are than always picking the faster path. Ends with the line that applies the fit
in a process (``osfd_torchrl.spiking.set_synapse_costs(...)``) and machine-readable ratios:

    choice/best time shipped: 1.02
    choice/best time fitted: 1.01

Usage: python benchmarks/bench_synapse.py [--threads 1] [--repeats 7] [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from scipy.optimize import nnls

from osfd_torchrl.spiking import backend as B

DENSE, EVENT = 2, 1
SHAPES = [(512, 512), (256, 256), (128, 128), (512, 4)]
BATCHES = [8, 16, 32, 64, 128, 256]
RATES = [0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8]


def best_ns(fn, repeats: int) -> float:
    """Best per-call time of ``fn`` over ``repeats`` rounds of enough calls for ~2 ms each."""
    fn()
    t0 = time.perf_counter()
    fn()
    calls = max(1, int(2e-3 / max(time.perf_counter() - t0, 1e-7)))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e9


def measure(shapes, batches, rates, repeats: int) -> list[dict]:
    ext, rows = B.kernel(), []
    for k, o in shapes:
        lin = torch.nn.Linear(k, o)
        w, b = lin.weight.detach(), lin.bias.detach()
        for n in batches:
            for rate in rates:
                x = (torch.rand(n, k) < rate).float()

                def call(mode, x=x, w=w, b=b):
                    return lambda: ext.synapse_forward(x, w, b, mode, 1)

                rows.append({"n": n, "k": k, "o": o, "rate": rate, "active": int(x.count_nonzero()),
                             "dense": best_ns(call(DENSE), repeats), "event": best_ns(call(EVENT), repeats)})
    return rows


def fit(rows: list[dict], shipped: dict[str, float], threads: int) -> dict[str, float]:
    """The model's linear terms by non-negative least squares (relative error: each row weighted 1/time)."""
    n, k, o, active = (np.array([r[c] for r in rows], float) for c in ("n", "k", "o", "active"))
    tiles = np.ceil(o / 16)
    gain = 1 + shipped["thread_gain"] * (threads - 1) * np.minimum(1.0, n / shipped["thread_batch"])
    dense_x = np.stack([np.ones_like(n), n * k / gain, n * k * o / gain, k * o / gain], 1)
    dense_t = np.array([r["dense"] for r in rows])
    dense_c, _ = nnls(dense_x / dense_t[:, None], np.ones_like(dense_t))
    big = active * 4 > shipped["l1_bytes"]
    event_x = np.stack([k * tiles * 16, n * k, n * tiles, active * tiles * ~big, active * tiles * big], 1)
    event_t = np.array([r["event"] for r in rows])
    event_c, _ = nnls(event_x / event_t[:, None], np.ones_like(event_t))
    fitted = dict(shipped)
    fitted.update(zip(("dense_call", "dense_input", "dense_mac", "dense_weight"), dense_c))
    fitted.update(zip(("transpose", "compact", "sample_tile", "add", "add_l2"), event_c))
    if not big.any():
        fitted["add_l2"] = shipped["add_l2"]
    return fitted


def judge(rows: list[dict], costs: dict[str, float], threads: int) -> dict[str, float]:
    """Prediction error and the cost of the model's choices (time chosen / time of the faster path)."""
    previous = B.set_synapse_costs(**costs)
    try:
        err, chosen, best, right = [], 0.0, 0.0, 0
        for r in rows:
            d, e, event = B.synapse_plan(r["n"], r["k"], r["o"], r["active"], True, threads)
            err += [abs(d - r["dense"]) / r["dense"], abs(e - r["event"]) / r["event"]]
            chosen += r["event"] if event else r["dense"]
            best += min(r["event"], r["dense"])
            right += event == (r["event"] < r["dense"])
    finally:
        B.set_synapse_costs(**previous)
    return {"error": float(np.median(err)), "choice/best": chosen / best, "right": right / len(rows)}


def crossover(rows: list[dict], n: int, k: int, o: int, costs: dict[str, float] | None, threads: int) -> str:
    """The highest firing rate of the grid at which event-driven is faster (measured, or as predicted)."""
    previous = B.set_synapse_costs(**costs) if costs else None
    try:
        wins = []
        for r in rows:
            if (r["n"], r["k"], r["o"]) != (n, k, o):
                continue
            if costs is None:
                wins.append((r["rate"], r["event"] < r["dense"]))
            else:
                wins.append((r["rate"], B.synapse_plan(n, k, o, r["active"], True, threads)[2]))
    finally:
        if previous:
            B.set_synapse_costs(**previous)
    rates = [rate for rate, win in wins if win]
    return f"{max(rates):.2f}" if rates else "never"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="a smaller grid (a smoke run)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    if B.kernel() is None:
        raise SystemExit(f"the fused kernel is unavailable: {B.unavailable_reason()}")
    shapes, batches, rates = (SHAPES[:2], BATCHES[::2], RATES[::2]) if args.quick else (SHAPES, BATCHES, RATES)
    rows = measure(shapes, batches, rates, args.repeats)
    shipped = B.synapse_costs()
    fitted = fit(rows, shipped, args.threads)
    print(f"synapse cost model, {args.threads} thread(s), {len(rows)} measured calls (ns per term)")
    print(f"  {'term':<13}{'shipped':>10}{'fitted':>10}")
    for name in ("dense_call", "dense_input", "dense_mac", "dense_weight", "transpose", "compact", "sample_tile",
                 "add", "add_l2"):
        print(f"  {name:<13}{shipped[name]:>10.4g}{fitted[name]:>10.4g}")
    verdicts = {"shipped": judge(rows, shipped, args.threads), "fitted": judge(rows, fitted, args.threads)}
    for label, v in verdicts.items():
        print(f"  {label}: median prediction error {v['error']:.0%}, picks the faster path in {v['right']:.0%} "
              f"of calls, its choices cost {v['choice/best']:.3f}x the faster path's time")
    print("\nhighest firing rate at which event-driven is faster (measured / shipped model / fitted model)")
    for k, o in shapes:
        for n in batches:
            print(f"  {k:>4}->{o:<4} batch {n:>3}: {crossover(rows, n, k, o, None, args.threads):>6} / "
                  f"{crossover(rows, n, k, o, shipped, args.threads):>6} / "
                  f"{crossover(rows, n, k, o, fitted, args.threads):>6}")
    changed = ", ".join(f"{k}={fitted[k]:.4g}" for k in fitted if fitted[k] != shipped[k])
    print(f"\napply the fit in a process: osfd_torchrl.spiking.set_synapse_costs({changed})")
    for label, v in verdicts.items():
        print(f"choice/best time {label}: {v['choice/best']:.2f}")


if __name__ == "__main__":
    main()
