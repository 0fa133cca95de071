"""Firing statistics of a spiking core on data, without touching its code path (hooks only).

``spiking_stats(core, td)`` runs the core once (no grad) on a tensordict of collected steps and
returns, per LIF layer, the mean firing rate and the mean leak factor tau (recomputed with
``adaptive_tau`` from the layer's feature ``core.leak_feature`` and the stored previous one; the fixed
tau otherwise). ``layer_activity`` returns the same per step: the spikes' rate and tau of every sample.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.modules import set_recurrent_mode

from ..spiking import adaptive_tau
from .lif_core import LIFCore
from .td_access import IS_INIT


def find_cores(module: torch.nn.Module) -> list[LIFCore]:
    return [m for m in module.modules() if isinstance(m, LIFCore)]


@torch.no_grad()
def layer_activity(core: LIFCore, td: TensorDictBase) -> list[dict[str, torch.Tensor]]:
    """Per LIF layer, ``{"rate": [N], "tau": [N]}``: each step's fraction of firing neurons and its leak
    (the mean over the layer's leak groups; a float tensor of the fixed tau for a fixed leak).

    ``td`` holds independent steps (any batch shape, flattened to ``N``, state keys stored); each is
    replayed as a length-1 sequence from its stored state, exactly as the single-transition replay does.
    """
    n_layers = len(core.synapses)
    spikes: list[list[torch.Tensor]] = [[] for _ in range(n_layers)]
    currents: list[list[torch.Tensor]] = [[] for _ in range(n_layers)]
    inputs: list[list[torch.Tensor]] = [[] for _ in range(n_layers)]
    hooks = []
    consumers = list(core.synapses[1:]) + [core.readout]
    for i, mod in enumerate(consumers):
        if mod is not None:
            hooks.append(mod.register_forward_pre_hook(lambda m, args, i=i: spikes[i].append(args[0].detach())))
    for i, syn in enumerate(core.synapses):
        hooks.append(syn.register_forward_pre_hook(lambda m, args, i=i: inputs[i].append(args[0].detach())))
        hooks.append(syn.register_forward_hook(lambda m, args, out, i=i: currents[i].append(out.detach())))
    try:
        flat = td.reshape(-1).select(*core.in_keys).clone().unsqueeze(-1)
        with set_recurrent_mode(True):
            core(flat)
    finally:
        for h in hooks:
            h.remove()
    n = flat.shape[0]
    fresh = flat[IS_INIT].reshape(-1) if IS_INIT in flat.keys() else torch.zeros(n, dtype=torch.bool)
    out = []
    for i in range(n_layers):
        layer: dict[str, torch.Tensor] = {}
        if spikes[i]:
            layer["rate"] = torch.stack([s.reshape(n, -1).float().mean(1) for s in spikes[i]]).mean(0)
        if core.adaptive and core.feature_key:
            c = currents[i][0]
            f = core.leak_feature(i, c, inputs[i][0])
            psi = core.layer_views(flat[core.feature_key], "psi")[i].reshape(f.shape)
            tau = adaptive_tau(f, psi * (~fresh).reshape(-1, *[1] * (f.dim() - 1)), core.tau_min, core.tau_max,
                               core.beta, core._feature_dims[i], core.cos_center)
            layer["tau"] = tau.reshape(n, -1).mean(1)
        elif core.carry or core.time_steps > 1:
            layer["tau"] = torch.full((n,), float(core.tau))
        out.append(layer)
    return out


def spiking_stats(core: LIFCore, td: TensorDictBase, prefix: str = "") -> dict[str, float]:
    """``{f"{prefix}rate_l{i}": ..., f"{prefix}tau_l{i}": ...}``: ``layer_activity``'s means over every step."""
    stats = {}
    for i, layer in enumerate(layer_activity(core, td)):
        if "rate" in layer:
            stats[f"{prefix}rate_l{i}"] = layer["rate"].mean().item()
        if "tau" in layer:
            stats[f"{prefix}tau_l{i}"] = layer["tau"].mean().item() if core.adaptive else float(core.tau)
    return stats


@torch.no_grad()
def trajectory_activity(core: LIFCore, observations: torch.Tensor) -> list[dict[str, torch.Tensor]]:
    """``layer_activity`` along one episode ``observations: [T, *obs]``, stepped as a policy acts: fresh
    membranes at the first step, then each step's state carried to the next. Returns per layer
    ``{"rate": [T], "tau": [T]}`` (tau of step t: the leak that step applied)."""
    if not core.state_keys:  # stateless (snn, qann): every step is fresh
        fresh = torch.ones(len(observations), 1, dtype=torch.bool)
        return layer_activity(core, TensorDict({core.in_key: observations, IS_INIT: fresh}, [len(observations)]))
    state = {k: torch.zeros(1, *core._state_shapes[k], dtype=core._param_dtype) for k in core.state_keys}
    steps = []
    for t, obs in enumerate(observations):
        td = TensorDict({core.in_key: obs[None], IS_INIT: torch.tensor([[t == 0]]), **state}, [1])
        steps.append(td.clone())
        out = core(td)
        state = {k: out["next", k] for k in core.state_keys}
    return layer_activity(core, torch.cat(steps))
