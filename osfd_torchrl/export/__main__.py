"""Export a trained spiking policy to NIR (docs/design.md §7), and check the file in other SNN libraries.

    python -m osfd_torchrl.export RUN_DIR [--out policy.nir] [--freeze-tau] [--verify snntorch,norse]

RUN_DIR is a training run's directory (config.yaml and checkpoint.pt, loaded with weights_only=True).
The graph is Input -> [Flatten] -> Affine | Conv2d -> CubaLIF -> ... -> Affine (read-out) -> Output, one
forward-Euler step of length --dt per decision (the neuron is exact for any dt; 1e-4 is the step snnTorch
fixes), reset by subtraction (metadata "reset": "subtract" on every neuron node). After writing, the file is
read back with nir.read and must give the same graph.

Families: osfd_fixed, qann and snn export exactly; osfd (adaptive leak, no NIR primitive) is refused unless
--freeze-tau, which measures each layer's mean tau over --episodes evaluation episodes and reports how often
the frozen graph picks the adaptive policy's action; ann (ReLU) and drqn (LSTM) are refused.

--verify READERS records --steps greedy steps of the policy in the run's evaluation env, runs them through
each reader's import of the file (state kept, reset at every episode start) and prints the action agreement
and the largest output and membrane differences against the policy (for --freeze-tau: against the frozen
graph). A bad value stops with one line, `error: ...`, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..cli import OneLineParser, checked, positive_int
from ..errors import ConfigError
from ..extras import MissingExtra

_positive_float = checked(float, lambda v: 0 < v < float("inf"), "a number > 0")


def _readers(text: str) -> list[str]:
    from .readers import READERS

    names = [n.strip() for n in text.split(",") if n.strip()]
    allowed = (*READERS, "osfd_torchrl")
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: a comma-separated list of {', '.join(allowed)}")
    return names


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m osfd_torchrl.export", description=__doc__,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a training run's directory")
    p.add_argument("--out", type=Path, default=None, help="the NIR file to write (default: RUN_DIR/policy.nir)")
    p.add_argument("--freeze-tau", action="store_true",
                   help="osfd only: export the adaptive leak frozen at each layer's mean tau over --episodes "
                        "evaluation episodes (an approximation; its action agreement is reported)")
    p.add_argument("--episodes", type=positive_int, default=20,
                   help="evaluation episodes for --freeze-tau (default 20, the run's evaluation protocol)")
    p.add_argument("--max-steps", type=positive_int, default=None,
                   help="decisions per episode at most for --freeze-tau (default: the env's limit)")
    p.add_argument("--dt", type=_positive_float, default=None,
                   help="the Euler step the graph is written for (default 1e-4, what snnTorch 1.0 fixes)")
    p.add_argument("--neuron", choices=("cubalif", "lif"), default="cubalif",
                   help="NIR neuron node: cubalif (default, instantaneous synapse; Norse honours its reset) or "
                        "lif (NIR's plain LIF; snnTorch reads it, Norse does not)")
    p.add_argument("--verify", type=_readers, default=None, metavar="READERS",
                   help="comma-separated readers to run the file in: snntorch, norse, osfd_torchrl")
    p.add_argument("--steps", type=positive_int, default=200, help="recorded steps for --verify (default 200)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    return p


def run(args: argparse.Namespace) -> dict:
    from . import DEFAULT_DT, find_core, read_nir, to_nir, write_nir
    from .mapping import chain

    dt = DEFAULT_DT if args.dt is None else args.dt
    graph = to_nir(args.run_dir, freeze_tau=bool(args.freeze_tau), dt=dt, neuron=args.neuron,
                   episodes=args.episodes, max_steps=args.max_steps)
    out = args.out if args.out is not None else args.run_dir / "policy.nir"
    write_nir(graph, out)  # reads it back and compares
    meta = graph.metadata
    result = {"path": str(out), "family": str(meta["family"]), "exact": bool(meta["exact"]),
              "nodes": [f"{name}:{type(graph.nodes[name]).__name__}" for name in chain(graph)],
              "dt": float(meta["dt"]), "tau": [float(t) for t in meta["tau"]], "round_trip": "identical"}
    if "freeze_tau" in meta:
        result["freeze_tau"] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in meta["freeze_tau"].items()}
    if args.verify:
        from ..training.load import load_env, load_policy
        from .compare import policy_trace, reader_trace, record_observations, verify
        from .readers import OwnReader

        policy = load_policy(args.run_dir)
        core = find_core(policy)
        obs, init = record_observations(load_env(args.run_dir), policy, args.steps)
        graph = read_nir(out)
        reference = reader_trace(OwnReader(graph), obs, init) if core.adaptive else policy_trace(core, obs, init)
        result["verify"] = verify(graph, core, obs, init, args.verify, reference=reference)
        result["verify_against"] = "the frozen graph (GraphRunner)" if core.adaptive else "the policy"
    return result


def summary(result: dict) -> str:
    lines = [f"{result['family']} -> {result['path']} ({'exact' if result['exact'] else 'approximate'}; "
             f"dt {result['dt']:g}; tau per layer {', '.join(f'{t:.4g}' for t in result['tau'])}; "
             f"nir.read round trip: {result['round_trip']})",
             "  " + " -> ".join(result["nodes"])]
    ft = result.get("freeze_tau")
    if ft is not None and "action_agreement" in ft:
        lines.append(f"  frozen tau: the frozen graph picks the adaptive policy's action at "
                     f"{100 * ft['action_agreement']:.1f}% of {ft['steps']} steps ({ft['episodes']} episodes)")
    for name, r in result.get("verify", {}).items():
        mem = ", ".join(f"{m:.2g}" for m in r["max_abs_membrane"])
        lines.append(f"  {name} {r['version']}: same action at {100 * r['action_agreement']:.1f}% of {r['steps']} "
                     f"steps; max |output diff| {r['max_abs_output']:.2g}; max |membrane diff| per layer {mem} "
                     f"(against {result['verify_against']})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        result = run(args)
    except (ConfigError, MissingExtra) as err:  # a bad value, or a run whose env needs an extra not installed
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else summary(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
