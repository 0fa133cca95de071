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

Usage: python benchmarks/bench_state.py [--envs maze pacman] [--frames 1500]
"""

from __future__ import annotations

import argparse
import time

import torch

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


def phases(model: str, env: str, frames: int) -> dict[str, float]:
    cfg = compose_config("logger.progress=false", f"env={ENVS[env]}", "algo=ddqn", f"model={model}",
                         "model.backbone=grid", "check_finite=false")
    torch.manual_seed(0)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1))
    collector = make_collector(cfg, learner.policy, 10**9)
    batches = iter(collector)
    seen = 0
    while seen < max(frames, int(cfg.algo.init_random_frames) + 200):  # warm-up: the buffer holds minibatches
        data = next(batches)
        seen += data.numel()
        learner._store(data)
    per_batch = data.numel()
    collect = best_of(lambda: next(batches)) / per_batch
    store = best_of(lambda: learner._store(data)) / per_batch
    sample = best_of(lambda: learner._sample())
    minibatch = learner._sample()

    def loss_step():
        loss = learner.loss(minibatch)["loss"]
        learner.optim.zero_grad()
        loss.backward()
        learner.optim.step()
    loss = best_of(loss_step)
    collector.shutdown()
    probe = build_env(cfg.env, 0, 1)
    item = learner.replay_item_bytes(probe)
    state = sum(t[0].numel() * t.element_size() for k, t in learner.buffer[:1].items(True, True)
                if isinstance(k, str) and k in getattr(learner, "state_keys", []))
    probe.close()
    every = float(cfg.algo.train_every)
    return {"collect": collect * 1e6, "store": store * 1e6, "sample": sample * 1e6, "loss": loss * 1e6,
            "frame": (collect + store + (sample + loss) / every) * 1e6, "item_bytes": item, "state_bytes": state}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--frames", type=int, default=1500, help="warm-up frames before timing (at least the "
                                                              "config's init_random_frames + 200)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print("Double-DQN, grid net, one thread: µs per frame (collect, store, all) and per update (sample, loss)")
    print(f"{'config':<22}{'collect':>9}{'store':>8}{'sample':>9}{'loss':>9}{'frame':>9}{'item B':>9}{'state B':>9}")
    lines = []
    for env in args.envs:
        got = {m: phases(m, env, args.frames) for m in ("ann", "osfd")}
        for m, r in got.items():
            print(f"{m + ' ' + env:<22}{r['collect']:>9.0f}{r['store']:>8.1f}{r['sample']:>9.0f}{r['loss']:>9.0f}"
                  f"{r['frame']:>9.0f}{r['item_bytes']:>9}{r['state_bytes']:>9}")
        a, o = got["ann"], got["osfd"]
        for phase, unit in (("collect", "frame"), ("store", "frame"), ("sample", "update"), ("loss", "update"),
                            ("frame", "frame")):
            lines.append(f"phase osfd-ann dqn grid {env} {phase}: {o[phase] - a[phase]:+.0f} us/{unit}")
        lines.append(f"replay bytes osfd/ann dqn grid {env}: {o['item_bytes'] / a['item_bytes']:.1f}x "
                     f"({o['item_bytes']} vs {a['item_bytes']}; state {o['state_bytes']})")
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
