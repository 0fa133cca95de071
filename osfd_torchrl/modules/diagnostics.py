"""Firing statistics of a spiking core on data, without touching its code path (hooks only).

``spiking_stats(core, td)`` runs the core once (no grad) on a tensordict of collected steps and
returns, per LIF layer, the mean firing rate and the mean leak factor tau (recomputed with
``adaptive_tau`` from the layer's current and the stored previous feature; the fixed tau otherwise).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.modules import set_recurrent_mode

from ..spiking import adaptive_tau
from .lif_core import LIFCore
from .td_access import IS_INIT


def find_cores(module: torch.nn.Module) -> list[LIFCore]:
    return [m for m in module.modules() if isinstance(m, LIFCore)]


@torch.no_grad()
def spiking_stats(core: LIFCore, td: TensorDictBase, prefix: str = "") -> dict[str, float]:
    """``{f"{prefix}rate_l{i}": ..., f"{prefix}tau_l{i}": ...}`` over every step of ``td``.

    ``td`` holds independent steps (any batch shape, state keys stored); each is replayed as a
    length-1 sequence from its stored state, exactly as the single-transition replay does.
    """
    spikes: list[list[torch.Tensor]] = [[] for _ in core.synapses]
    currents: list[list[torch.Tensor]] = [[] for _ in core.synapses]
    hooks = []
    consumers = list(core.synapses[1:]) + [core.readout]
    for i, mod in enumerate(consumers):
        if mod is not None:
            hooks.append(mod.register_forward_pre_hook(lambda m, args, i=i: spikes[i].append(args[0].detach())))
    for i, syn in enumerate(core.synapses):
        hooks.append(syn.register_forward_hook(lambda m, args, out, i=i: currents[i].append(out.detach())))
    try:
        flat = td.reshape(-1).select(*core.in_keys).clone().unsqueeze(-1)
        with set_recurrent_mode(True):
            core(flat)
    finally:
        for h in hooks:
            h.remove()
    stats = {}
    for i in range(len(core.synapses)):
        if spikes[i]:
            stats[f"{prefix}rate_l{i}"] = torch.cat([s.float().flatten() for s in spikes[i]]).mean().item()
        if core.adaptive and core.feature_keys:
            c = currents[i][0]
            psi = flat[core.feature_keys[i]].reshape(c.shape)
            fresh = flat[IS_INIT].reshape(-1)
            fdims = core._feature_dims[i]
            tau = adaptive_tau(c, psi * (~fresh).reshape(-1, *[1] * (c.dim() - 1)), core.tau_min, core.tau_max,
                               core.beta, fdims)
            stats[f"{prefix}tau_l{i}"] = tau.mean().item()
        elif core.carry or core.time_steps > 1:
            stats[f"{prefix}tau_l{i}"] = core.tau
    return stats
