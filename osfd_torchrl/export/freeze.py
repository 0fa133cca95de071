"""An adaptive-leak policy (``osfd``, paper eq. 15) frozen to one tau per layer for NIR, and what it costs.

NIR's neuron constants are fixed arrays; eq. 15 recomputes tau every step from the cosine of consecutive
synaptic currents, which no NIR node can say. ``freeze_tau`` runs the adaptive policy greedily for whole
evaluation episodes, takes each layer's mean tau over every step (``modules.diagnostics.spiking_stats``,
the same number as the ``tau_l{i}`` column of ``metrics.csv``), builds the frozen graph, replays the
recorded observations through it (``GraphRunner``: the file alone, reset at each episode start), and
reports how often its greedy action equals the adaptive policy's (docs/design.md §7).
"""

from __future__ import annotations

import torch
from torchrl.envs import ExplorationType, set_exploration_type

from ..errors import ConfigError
from ..modules import IS_INIT
from ..modules.diagnostics import spiking_stats
from .compare import ensure_primer
from .simulate import GraphRunner


@torch.no_grad()
def record_episodes(env, policy, core, episodes: int, max_steps: int | None = None) -> list:
    """``episodes`` greedy episodes of ``policy`` (TorchRL's deterministic exploration), one tensordict
    ``[T]`` each, holding what ``core`` read (observation, state keys, ``is_init``) and wrote (``out_key``)."""
    if episodes < 1:
        raise ConfigError(f"episodes={episodes}: measuring a frozen tau needs at least one episode")
    ensure_primer(env, policy)
    cap = int(max_steps) if max_steps else 100_000
    runs = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(int(episodes)):
            data = env.rollout(cap, policy, break_when_any_done=True)
            if data.batch_dims > 1:
                data = data.reshape(-1, data.shape[-1])[0]
            missing = [k for k in [*core.in_keys, core.out_key] if k not in data.keys(True)]
            if missing:
                raise ConfigError(f"the policy's rollout lacks {missing}: pass the policy that runs the core")
            runs.append(data.select(*core.in_keys, core.out_key).clone())
    return runs


def mean_tau(core, runs: list) -> list[float]:
    """Each LIF layer's tau averaged over every step of ``runs`` (and every leak group of a layer)."""
    flat = torch.cat([r.reshape(-1) for r in runs])
    stats = spiking_stats(core, flat.select(*core.in_keys))
    return [float(stats[f"tau_l{i}"]) for i in range(len(core.synapses))]


@torch.no_grad()
def agreement(graph, runs: list, out_key) -> dict:
    """How often the graph's greedy action (``GraphRunner``) equals the recorded policy's on its own episodes."""
    runner = GraphRunner(graph)
    same = total = 0
    for data in runs:
        obs, init = data["observation"], data[IS_INIT].reshape(-1)
        theirs = data[out_key].argmax(-1)
        for t in range(obs.shape[0]):
            if bool(init[t]) or t == 0:
                runner.reset()
            ours = runner.decide(obs[t:t + 1])[0].argmax(-1)
            same += int(ours == theirs[t])
            total += 1
    return {"episodes": len(runs), "steps": total, "action_agreement": same / max(total, 1)}


def freeze_tau(core, env, policy, *, episodes: int = 20, max_steps: int | None = None, build=None) -> tuple:
    """``(taus, report, graph)``: the mean tau per layer over ``episodes`` greedy episodes of ``policy`` in
    ``env``, and the frozen graph's action agreement with the adaptive policy on those episodes.
    ``build(taus)`` makes the graph (``mapping.core_to_nir`` with the caller's options)."""
    if not core.adaptive:
        raise ConfigError(f"freeze_tau: the core's leak is fixed (tau={core.tau}); it exports exactly as it is")
    runs = record_episodes(env, policy, core, episodes, max_steps)
    taus = mean_tau(core, runs)
    graph = build(taus)
    report = {"tau": taus, **agreement(graph, runs, core.out_key)}
    return taus, report, graph
