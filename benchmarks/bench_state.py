"""Where an OSFD training loop's time per frame goes, phase by phase, beside the ANN's of the same config:
the membrane state's bookkeeping made visible (issue 39: measure first, then cut).

For Double DQN (``algo=ddqn`` as shipped) on the grid net, each phase is timed alone on the learner and
collector ``osfd_torchrl.train`` builds (one thread, best of rounds, after a warm-up that fills the buffer):

- ``collect``: one collector batch (env steps, the policy's acting steps, the primer's partial resets, the
  collector's own bookkeeping), per frame;
- ``store``: ``QLearner._store`` of that batch (the replay keys selected, ``buffer.extend``), per frame;
- ``sample``: one minibatch drawn (``QLearner._sample``: the gather of every replay key), per update;
- ``loss``: the loss module's forward, backward and the optimizer step on a drawn minibatch, per update;
- per frame in all: collect + store + (sample + loss) / ``algo.train_every``.

Then the replay item's bytes (``QLearner.replay_item_bytes``) and the state's share of them. Lines such as
``phase osfd-ann dqn grid maze collect: +95 us/frame`` and ``replay bytes osfd/ann dqn grid maze: 18.7x`` end
the output: the numbers to cut, measured in one run.

``--layout-probe`` measures what the state's *layout* costs, apart from the neuron: the ANN's loop again
with a carried dummy state of the OSFD grid net's bytes (1,056 membrane + 1,056 feature floats per board),
held in 6 keys (the per-layer ``lif_v0..2``, ``lif_psi0..2`` of versions before the packed state), 2
(all membranes, all features, as the core holds them now and TorchRL's LSTM carries ``h`` and ``c``) or
1, each read and written anew at every step and stored with the transition as the OSFD learner stores its
state. Lines ``layout probe dqn grid maze <k> keys collect: +X us/frame`` (and
store, sample) give each layout's cost over the stateless ANN, measured in one run.

``--paired-loss`` times the ANN's and OSFD's loss steps in alternation in one process (``paired loss step
osfd/ann dqn grid maze: median .. / .. us (X), best .. / .. us``); the phases above time each model alone, one
after the other, so the machine's drift between them enters their difference. ``--loss-backends`` times
OSFD's loss step with the fused kernel and the reference path in alternation, in one process (``loss
backends osfd dqn grid maze fused/reference: best .. / .. us, median .. / .. us``).

Usage: python benchmarks/bench_state.py [--envs maze pacman] [--frames 1500] [--layout-probe] [--rounds 5]
       [--paired-loss] [--loss-backends]
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import TensorDictPrimer

from osfd_torchrl.spiking.backend import set_fused
from osfd_torchrl.training.builders import build_env
from osfd_torchrl.training.collectors import make_collector
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.learner import make_learner

ENVS = {"maze": "u_shape", "pacman": "mediumClassic"}


def best_of(fn, rounds: int = 5) -> float:
    """The best of ``rounds`` timings of ``fn()`` (seconds)."""
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


GRID_STATE = (32 * 3 * 3 + 64 * 2 * 2 + 512,) * 2  # floats per board: membranes, features (grid net, r=1)


class CarriedState(TensorDictModuleBase):
    """A dummy recurrent state of ``sizes`` floats per board in ``len(sizes)`` keys: read at every step and
    written anew to ``("next", key)`` (as a LIF core writes its state), zeros at reset (its primer)."""

    def __init__(self, sizes: tuple[int, ...]) -> None:
        super().__init__()
        self.sizes = sizes
        self.keys_ = [f"probe_s{i}" for i in range(len(sizes))]
        self.in_keys, self.out_keys = list(self.keys_), [("next", k) for k in self.keys_]

    def make_tensordict_primer(self):
        return TensorDictPrimer(Composite({k: Unbounded(shape=(n,)) for k, n in zip(self.keys_, self.sizes)}),
                                default_value=0.0, expand_specs=True)

    def forward(self, td):
        for k in self.keys_:
            td.set(("next", k), td.get(k) * 0.5)  # a new tensor per key and step, as the kernel returns
        return td


def layout_sizes(keys: int) -> tuple[int, ...]:
    """The grid net's state floats split into ``keys`` keys (6: per layer; 2: membranes, features; 1: all)."""
    if keys == 6:
        return (32 * 3 * 3, 64 * 2 * 2, 512) * 2
    if keys == 2:
        return GRID_STATE
    return (sum(GRID_STATE),)


def alternated(calls: dict, rounds: int) -> dict[str, list[float]]:
    """Each call of ``calls`` (name -> function) timed in alternation, ``rounds`` times (a, b, a, b, ...: the
    machine's drift hits all alike); seconds per call, sorted, per name."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            t0 = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - t0)
    return {k: sorted(v) for k, v in times.items()}


def paired_backends(loss_step, rounds: int) -> dict[str, list[float]]:
    """The loss step with the fused kernel and with the reference path, in alternation (``alternated``)."""
    def on(fused: bool):
        def call():
            set_fused(fused)
            loss_step()
        return call
    previous = set_fused(True)
    try:
        return alternated({"fused": on(True), "reference": on(False)}, rounds)
    finally:
        set_fused(previous)


def mid(sorted_times: list[float]) -> float:
    """The median (upper, for an even count) of sorted timings, as the printed lines give it."""
    return sorted_times[len(sorted_times) // 2]


def warmed_up(model: str, env: str, frames: int, probe_keys: int = 0):
    """The learner and collector ``osfd_torchrl.train`` builds, after a warm-up that fills the buffer:
    (cfg, learner, the collector, its batch iterator, the last batch)."""
    cfg = compose_config("logger.progress=false", f"env={ENVS[env]}", "algo=ddqn", f"model={model}",
                         "model.backbone=grid", "check_finite=false")
    torch.manual_seed(0)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1))
    policy = learner.policy
    if probe_keys:  # the ANN with a carried dummy state (--layout-probe), stored as OSFD stores its state
        carried = CarriedState(layout_sizes(probe_keys))
        policy = TensorDictSequential(carried, learner.policy)
        learner.replay_keys = [*learner.replay_keys, *carried.keys_]
    collector = make_collector(cfg, policy, 10**9)
    batches = iter(collector)
    seen = 0
    while seen < max(frames, int(cfg.algo.init_random_frames) + 200):  # warm-up: the buffer holds minibatches
        data = next(batches)
        seen += data.numel()
        learner._store(data)
    return cfg, learner, collector, batches, data


def loss_step_of(learner):
    """One loss step on one drawn minibatch: the loss's forward, backward and the optimizer step."""
    minibatch = learner._sample()

    def loss_step():
        loss = learner.loss(minibatch)["loss"]
        learner.optim.zero_grad()
        loss.backward()
        learner.optim.step()
    return loss_step


def paired_models(env: str, frames: int, rounds: int) -> dict[str, list[float]]:
    """The ANN's and OSFD's loss steps (``loss_step_of``) in one process, in alternation (``alternated``)."""
    steps = {}
    for model in ("ann", "osfd"):
        _, learner, collector, _, _ = warmed_up(model, env, frames)
        collector.shutdown()
        steps[model] = loss_step_of(learner)
    return alternated(steps, rounds)


def phases(model: str, env: str, frames: int, probe_keys: int = 0, rounds: int = 5,
           backends: bool = False) -> dict[str, float]:
    cfg, learner, collector, batches, data = warmed_up(model, env, frames, probe_keys)
    per_batch = data.numel()
    collect = best_of(lambda: next(batches), rounds) / per_batch
    store = best_of(lambda: learner._store(data), rounds) / per_batch
    sample = best_of(lambda: learner._sample(), rounds)
    loss_step = loss_step_of(learner)
    loss = best_of(loss_step, rounds)
    paired = paired_backends(loss_step, rounds) if backends else None
    collector.shutdown()
    probe = build_env(cfg.env, 0, 1)
    item = learner.replay_item_bytes(probe)
    state = sum(t[0].numel() * t.element_size() for k, t in learner.buffer[:1].items(True, True)
                if isinstance(k, str) and (k in getattr(learner, "state_keys", []) or k.startswith("probe_")))
    probe.close()
    every = float(cfg.algo.train_every)
    return {"collect": collect * 1e6, "store": store * 1e6, "sample": sample * 1e6, "loss": loss * 1e6,
            "frame": (collect + store + (sample + loss) / every) * 1e6, "item_bytes": item, "state_bytes": state,
            "paired": paired}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--layout-probe", action="store_true", help="also the ANN with a dummy state of the grid "
                    "net's bytes in 6, 2 and 1 keys (the layout's own cost)")
    ap.add_argument("--frames", type=int, default=1500, help="warm-up frames before timing (at least the "
                                                              "config's init_random_frames + 200)")
    ap.add_argument("--rounds", type=int, default=5, help="each phase's time: the best of this many (more: "
                    "steadier on a noisy machine)")
    ap.add_argument("--paired-loss", action="store_true", help="also the ANN's and OSFD's loss steps in "
                    "alternation, in one process (paired: steadier than the phases' best-of on a noisy machine)")
    ap.add_argument("--loss-backends", action="store_true", help="also OSFD's loss step with the fused kernel "
                    "and the reference path in alternation, in one process (paired)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print("Double-DQN, grid net, one thread: µs per frame (collect, store, all) and per update (sample, loss)")
    print(f"{'config':<22}{'collect':>9}{'store':>8}{'sample':>9}{'loss':>9}{'frame':>9}{'item B':>9}{'state B':>9}")
    lines = []
    for env in args.envs:
        got = {m: phases(m, env, args.frames, rounds=args.rounds, backends=args.loss_backends and m == "osfd")
               for m in ("ann", "osfd")}
        for m, r in got.items():
            print(f"{m + ' ' + env:<22}{r['collect']:>9.0f}{r['store']:>8.1f}{r['sample']:>9.0f}{r['loss']:>9.0f}"
                  f"{r['frame']:>9.0f}{r['item_bytes']:>9}{r['state_bytes']:>9}")
        a, o = got["ann"], got["osfd"]
        for phase, unit in (("collect", "frame"), ("store", "frame"), ("sample", "update"), ("loss", "update"),
                            ("frame", "frame")):
            lines.append(f"phase osfd-ann dqn grid {env} {phase}: {o[phase] - a[phase]:+.0f} us/{unit}")
        lines.append(f"replay bytes osfd/ann dqn grid {env}: {o['item_bytes'] / a['item_bytes']:.1f}x "
                     f"({o['item_bytes']} vs {a['item_bytes']}; state {o['state_bytes']})")
        if args.paired_loss:
            t = paired_models(env, args.frames, args.rounds)
            a_, o_ = t["ann"], t["osfd"]
            lines.append(f"paired loss step osfd/ann dqn grid {env}: median {mid(o_) * 1e6:.0f} / "
                         f"{mid(a_) * 1e6:.0f} us ({mid(o_) / mid(a_):.2f}x), best "
                         f"{o_[0] * 1e6:.0f} / {a_[0] * 1e6:.0f} us")
        if o["paired"]:
            f, r = o["paired"]["fused"], o["paired"]["reference"]
            lines.append(f"loss backends osfd dqn grid {env} fused/reference: best {f[0] * 1e6:.0f} / "
                         f"{r[0] * 1e6:.0f} us, median {mid(f) * 1e6:.0f} / {mid(r) * 1e6:.0f} us "
                         f"({mid(f) / mid(r):.2f}x)")
        if args.layout_probe:
            for keys in (6, 2, 1):
                r = phases("ann", env, args.frames, probe_keys=keys, rounds=args.rounds)
                print(f"{f'ann+{keys} keys ' + env:<22}{r['collect']:>9.0f}{r['store']:>8.1f}{r['sample']:>9.0f}"
                      f"{r['loss']:>9.0f}{r['frame']:>9.0f}{'':>9}{r['state_bytes']:>9}")
                for phase, unit in (("collect", "frame"), ("store", "frame"), ("sample", "update")):
                    lines.append(f"layout probe dqn grid {env} {keys} keys {phase}: "
                                 f"{r[phase] - a[phase]:+.0f} us/{unit}")
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
