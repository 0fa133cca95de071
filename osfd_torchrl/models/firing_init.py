"""A spiking network that fires from its first step: data-dependent scaling of each layer's synapse.

PyTorch's default init with threshold 1 leaves a fresh grid net nearly silent on real observations
(conv1 fires ~3%, conv2 and FC1 ~0%): its output is then the read-out's bias and the surrogate gradient
starts far from threshold. ``calibrate_firing`` scales each synapse (weight and bias by one factor,
layer by layer from the input, on one batch of real observations), so that a ``rate`` fraction of the
layer's neurons fire on a fresh step: LSUV's data-dependent, layer-sequential scaling (Mishkin & Matas,
"All you need is a good init", ICLR 2016) with the firing rate as the statistic, as threshold balancing
in ANN-to-SNN conversion sets a layer's scale from its input currents (Diehl et al. 2015). On a fresh
step ``u = c`` and ``c = s * (W x + b)``, so the rate is exactly the fraction of ``W x + b`` above
``threshold / s``: the factor comes from one quantile, no search.
"""

from __future__ import annotations

import torch
from torch import nn

from ..modules.lif_core import LIFCore

INIT_CHOICES = ("default", "firing")
INIT_KEYS = ("init", "init_rate")  # the model.* keys of this initialisation (a spiking family's config has them)
SILENT_RATE = 1e-3  # a layer firing below this on the first batch is "silent" (the warning's threshold)


def _weighted(module: nn.Module) -> nn.Module:
    """The module holding a synapse's weight (a ``Sequential``'s last module, e.g. Flatten -> Linear)."""
    inner = module[-1] if isinstance(module, nn.Sequential) and len(module) else module
    if not isinstance(getattr(inner, "weight", None), torch.Tensor):
        raise ValueError(f"calibrate_firing scales a synapse's weight; {type(module).__name__} has none")
    return inner


@torch.no_grad()
def fresh_rates(core: LIFCore, observations: torch.Tensor) -> list[float]:
    """Each LIF layer's firing rate on one fresh step (zero membranes) of ``observations: [N, *obs]``."""
    rates, h = [], observations.to(core._param_dtype)
    for syn in core.synapses:
        h = (syn(h) > core.threshold).to(h.dtype)
        rates.append(h.mean().item())
    return rates


@torch.no_grad()
def calibrate_firing(core: LIFCore, observations: torch.Tensor, rate: float = 0.1) -> list[float]:
    """Scale each synapse of ``core`` in place so that ``rate`` of its layer fires on a fresh step of
    ``observations: [N, *obs]`` (its input the calibrated layer below's spikes); returns the factors.

    Raises ``ValueError`` where a layer cannot reach the rate by scaling (fewer than ``rate`` of its
    currents are positive, e.g. a layer whose input is all zeros).
    """
    if not 0.0 < rate < 1.0:
        raise ValueError(f"rate must lie in (0, 1), got {rate}")
    if observations.shape[1:] != core.input_shape:
        raise ValueError(f"observations have per-sample shape {tuple(observations.shape[1:])}, the core takes "
                         f"{tuple(core.input_shape)}")
    factors, h = [], observations.to(core._param_dtype)
    for i, syn in enumerate(core.synapses):
        c = syn(h).flatten()
        q = torch.quantile(c, 1.0 - rate) if c.numel() <= 16_000_000 else c.kthvalue(int((1 - rate) * c.numel()))[0]
        if not q > 0:
            raise ValueError(f"layer {i} cannot fire at rate {rate:g} by scaling its synapse: only "
                             f"{(c > 0).float().mean().item():.1%} of its currents are positive on these "
                             f"{observations.shape[0]} observations")
        factor = float(core.threshold / q) * (1.0 + 1e-6)  # just past the quantile: ties fire, as u > theta
        inner = _weighted(syn)
        inner.weight.mul_(factor)
        if getattr(inner, "bias", None) is not None:
            inner.bias.mul_(factor)
        factors.append(factor)
        h = (syn(h) > core.threshold).to(h.dtype)
    return factors


def init_network(net: nn.Module, observations: torch.Tensor, init: str = "default", rate: float = 0.1,
                 name: str = "network") -> list[str]:
    """Apply ``init`` to every LIF core of ``net`` on ``observations: [N, *obs]``: ``"firing"`` calibrates
    each (``calibrate_firing``); ``"default"`` keeps PyTorch's init. Returns one warning line per core
    that still has a silent layer on a fresh step (its output is then constant and its gradient ~0)."""
    if init not in INIT_CHOICES:
        raise ValueError(f"init must be one of {INIT_CHOICES}, got {init!r}")
    lines = []
    for core in (m for m in net.modules() if isinstance(m, LIFCore)):
        if init == "firing":
            calibrate_firing(core, observations, rate)
        rates = fresh_rates(core, observations)
        silent = [i for i, r in enumerate(rates) if r < SILENT_RATE]
        if silent:
            shown = ", ".join(f"{r:.1%}" for r in rates)
            lines.append(f"{name} ({core.state_prefix}): LIF layer(s) {silent} silent at init on "
                         f"{observations.shape[0]} observations (firing {shown}); model.init=firing scales each "
                         "layer to fire")
    return lines
