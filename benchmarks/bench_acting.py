"""Acting and training latency of every model family against ``ann`` of the same widths.

Single thread, measured in one run, interleaved rounds; each figure is the best round (the least
disturbed one, as ``timeit`` advises: this shared VM adds +-10-20% noise to single rounds). Acting = one step-mode
call under ``torch.no_grad()`` on a tensordict that already holds the state keys (as in a
collector). Training = forward + backward of a ``[batch, 1]`` replay sample in recurrent mode (the
single-transition DQN path). Spiking layers' inputs are mostly zeros, so at batch 64 the acting step
sums the weights of active inputs instead of a dense matmul where that is cheaper (``OSFD_EVENT=0``
turns it off); the firing rates the measurement ran at are printed. Ends with machine-readable lines:

    ratio osfd/ann batch=1 acting: 1.23

With ``--backbone grid`` the models are the paper's DQN grid net (Conv 3x3/32 pad 1 -> Conv 2x2/64 ->
FC 512 -> read-out) on a binary ``[C, H, W]`` window (default 6x3x3: the maze's radius-1 window), the
maze and Pac-Man default.

Usage: python benchmarks/bench_acting.py [--obs 32] [--hidden 512 512] [--rounds 7]
       python benchmarks/bench_acting.py --backbone grid [--grid 6 3 3] [--hidden 512]
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from osfd_torchrl import FAMILIES, make_model
from osfd_torchrl.energy import EnergyMeter
from osfd_torchrl.modules import LIFCore

LABELS = {"snn": "snn(T=4)"}


def make_td(model, batch: tuple[int, ...], obs: tuple[int, ...], device="cpu") -> TensorDict:
    """The model's input with its state keys already there (as a collector holds them)."""
    x = torch.randn(*batch, *obs, device=device) if len(obs) == 1 else \
        (torch.rand(*batch, *obs, device=device) < 0.4).float()  # a grid: cells
    td = TensorDict({"observation": x,
                     "is_init": torch.zeros(*batch, 1, dtype=torch.bool, device=device)}, batch)
    if isinstance(model, LIFCore):
        for k in model.state_keys:
            td[k] = torch.rand(*batch, *model._state_shapes[k], device=device)
    elif "lstm_h" in model.in_keys:
        width = model[1].lstm.hidden_size
        td["lstm_h"] = torch.zeros(*batch, 1, width, device=device)
        td["lstm_c"] = torch.zeros(*batch, 1, width, device=device)
    return td


def lively_models(obs: tuple[int, ...], hidden, backbone: str = "mlp", device="cpu") -> dict:
    """Every family (snn with T=4) with weights scaled up for realistic firing, not an all-silent net."""
    models = {}
    for fam in FAMILIES:
        opts = {"time_steps": 4} if fam == "snn" else {}
        m = make_model(fam, obs, 4, backbone=backbone, hidden_sizes=tuple(hidden), **opts)
        with torch.no_grad():
            for name, p in m.named_parameters():
                if name.endswith("weight"):
                    p.mul_(3.0)
        models[fam] = m.to(device)
    return models


def step_cases(models: dict, batches, obs: tuple[int, ...], device="cpu") -> list:
    """``(family, batch, "acting" | "training", fn)``: one step-mode call under no_grad, and forward +
    backward of a ``[batch, 1]`` replay sample in recurrent mode."""
    cases = []
    for batch in batches:
        for fam, m in models.items():
            td = make_td(m, (batch,), obs, device)

            def act(m=m, td=td):
                with torch.no_grad():
                    m(td)

            seq_td = make_td(m, (batch, 1), obs, device)

            def train(m=m, td=seq_td):
                with set_recurrent_mode(True):
                    out = m(td.clone(False))
                out["action_value"].sum().backward()

            cases += [(fam, batch, "acting", act), (fam, batch, "training", train)]
    return cases


def timer(fn, iters: int) -> float:
    start = time.perf_counter()
    for _ in range(iters):
        fn()
    return (time.perf_counter() - start) / iters * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--obs", type=int, default=32)
    parser.add_argument("--hidden", type=int, nargs="+", default=[512, 512])
    parser.add_argument("--backbone", choices=["mlp", "grid"], default="mlp")
    parser.add_argument("--grid", type=int, nargs=3, default=[6, 3, 3], help="[C, H, W] of the grid backbone's input")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--budget-ms", type=float, default=150.0, help="time per measurement")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    obs = (args.obs,) if args.backbone == "mlp" else tuple(args.grid)

    models = lively_models(obs, args.hidden, args.backbone)
    cases = step_cases(models, (1, 64), obs)

    iters = {}
    for key in cases:  # warm up and size each measurement to the budget
        fam, batch, mode, fn = key
        for _ in range(20):
            fn()
        once = timer(fn, 20)
        iters[(fam, batch, mode)] = max(20, int(args.budget_ms * 1e3 / max(once, 1.0)))
    samples = {(f, b, m): [] for f, b, m, _ in cases}
    for _ in range(args.rounds):
        for fam, batch, mode, fn in cases:
            samples[(fam, batch, mode)].append(timer(fn, iters[(fam, batch, mode)]))
    med = {k: min(v) for k, v in samples.items()}

    print(f"backbone={args.backbone} obs={list(obs)} hidden={args.hidden} threads=1 rounds={args.rounds}"
          "  (microseconds per call, best of rounds)")
    print(f"{'family':<12}{'b=1 act':>10}{'b=1 train':>11}{'b=64 act':>10}{'b=64 train':>12}"
          f"{'  ratios vs ann (b1 act, b1 train, b64 act, b64 train)'}")
    for fam in FAMILIES:
        vals = [med[(fam, b, m)] for b in (1, 64) for m in ("acting", "training")]
        ratios = [v / med[("ann", b, m)] for v, (b, m) in zip(vals, [(1, "acting"), (1, "training"),
                                                                    (64, "acting"), (64, "training")])]
        print(f"{LABELS.get(fam, fam):<12}" + "".join(f"{v:>10.1f} " for v in vals)
              + "  " + "  ".join(f"{r:.2f}x" for r in ratios))
    print("firing rate per hidden layer at batch 64 (the inputs of the event-driven synapses):")
    for fam, m in models.items():
        if isinstance(m, LIFCore):
            with EnergyMeter(m) as meter, torch.no_grad():  # hooks: runs the layer-by-layer path
                m(make_td(m, (64,), obs))
            rates = [f"{n['firing_rate']:.0%}" for n in meter.summary()["neurons"].values()]
            print(f"  {LABELS.get(fam, fam):<11} {' / '.join(rates)}")
    print()
    for fam in FAMILIES:
        if fam == "ann":
            continue
        for b in (1, 64):
            for mode in ("acting", "training"):
                print(f"ratio {fam}/ann batch={b} {mode}: {med[(fam, b, mode)] / med[('ann', b, mode)]:.2f}")


if __name__ == "__main__":
    main()
