"""The OSFD neuron as pure functions (docs/design.md §1). No state, no modules: tensors in, tensors out.

    u_t = tau_t * v_{t-1} + c_t        charge (the input current is not decayed)
    s_t = H(u_t - theta)               strict: fires only when u_t > theta
    v_t = u_t - theta * s_t            soft reset (subtract the threshold)

    tau_t = tau_min + (tau_max - tau_min) * sigmoid(beta * (cos(psi_t, psi_{t-1}) - c0))   (paper eq. 15, c0 = 0)

The paper leaves psi_SNN open; ``PSI_READINGS`` are the readings a core can take (docs/design.md §1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import torch

from .surrogate import ATan, SpikeFn, heaviside

_DEFAULT_SURROGATE = ATan()
_COS_EPS = 1e-12

# What psi_SNN(s_t) of eq. 15 is, per layer (the kernel's code is the index):
#   "current_bias": the synaptic current W s + b, bias included (the first and second editions' reading:
#                   the bias is the same at every step and pulls cos toward 1, so tau barely moves);
#   "synaptic":     the current without its bias, W s (what the layer receives from the layer below);
#   "input":        the layer's input spikes s_{l-1} (the observation for the first layer).
# Only "current_bias" passes a gradient through tau (as the earlier editions did); the other readings
# treat the cosine as a gate computed from a detached feature.
PSI_READINGS = ("current_bias", "synaptic", "input")
LEGACY_PSI = "current_bias"  # what a run whose config predates model.psi used


# Each LIF value's range: (low, high, low excluded). LIFParameters checks them, and so does the training
# config's check (training/validate.py) for the model.* keys of the same names: one table for both.
LIF_RANGES: dict[str, tuple[float, float | None, bool]] = {
    "threshold": (0.0, None, True),
    "tau": (0.0, 1.0, False),
    "tau_min": (0.0, 1.0, False),
    "tau_max": (0.0, 1.0, False),
    "cos_center": (-1.0, 1.0, False),  # a cosine
}


def in_range(name: str, value: float) -> bool:
    lo, hi, lo_open = LIF_RANGES[name]
    return (value > lo if lo_open else value >= lo) and (hi is None or value <= hi)


def range_text(name: str) -> str:
    """``"be > 0"``, ``"lie in [0, 1]"``: what ``LIF_RANGES`` allows, in words."""
    lo, hi, lo_open = LIF_RANGES[name]
    return f"be {'>' if lo_open else '>='} {lo:g}" if hi is None else f"lie in [{lo:g}, {hi:g}]"


@dataclass(frozen=True)
class LIFParameters:
    """The neuron's constants, one frozen object (like Norse's ``LIFParameters``); validated here.

    Attributes:
        threshold: firing threshold ``theta`` (> 0).
        tau: fixed leak factor in [0, 1] (ignored when ``adaptive``).
        adaptive: leak from the similarity of consecutive features (eq. 15) instead of ``tau``.
        tau_min / tau_max / beta: the adaptive leak's range and slope (0 <= tau_min <= tau_max <= 1).
        cos_center: ``c0``, the cosine at which tau sits mid-range (eq. 15 as printed has 0; 0.5 puts
            tau's range over the cosines consecutive observations have: docs/design.md §1).
        psi: which feature the cosine compares, one of ``PSI_READINGS``.
        detach_reset: the soft-reset term passes no gradient.
    """

    threshold: float = 1.0
    tau: float = 0.5
    adaptive: bool = False
    tau_min: float = 0.1
    tau_max: float = 0.9
    beta: float = 5.0
    cos_center: float = 0.5
    psi: str = "synaptic"
    detach_reset: bool = False

    def __post_init__(self) -> None:
        for name in ("threshold", "tau", "tau_min", "tau_max", "beta", "cos_center"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"LIFParameters.{name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("adaptive", "detach_reset"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name in LIF_RANGES:
            if not in_range(name, getattr(self, name)):
                raise ValueError(f"{name} must {range_text(name)}, got {getattr(self, name)}")
        check_tau_range(self.tau_min, self.tau_max)
        if self.psi not in PSI_READINGS:
            raise ValueError(f"psi must be one of {PSI_READINGS}, got {self.psi!r}")

    @property
    def psi_has_grad(self) -> bool:
        """Whether tau passes a gradient to its feature (the legacy reading only)."""
        return self.psi == LEGACY_PSI

    @property
    def fresh_tau(self) -> float:
        """tau where the previous feature counts as zero (cos = 0): an episode's first step."""
        return self.tau_min + (self.tau_max - self.tau_min) / (1.0 + math.exp(self.beta * self.cos_center))

    @cached_property
    def kernel_args(self) -> tuple:
        """The constants in the order every fused-kernel entry point takes them."""
        return (self.tau, self.adaptive, self.tau_min, self.tau_max, self.beta, self.threshold, self.detach_reset,
                self.cos_center, PSI_READINGS.index(self.psi))


def lif_step(
    current: torch.Tensor,
    v: torch.Tensor | None,
    tau: float | torch.Tensor,
    threshold: float = 1.0,
    surrogate: SpikeFn = _DEFAULT_SURROGATE,
    detach_reset: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One LIF simulation step.

    Args:
        current: synaptic current ``c_t``, shape ``[*B, *F]``.
        v: residual membrane potential ``v_{t-1}``, same shape (zeros at episode start); None
            stands for zeros and skips the leak term.
        tau: leak factor, a float or a tensor broadcastable against ``v`` (per sample ``[*B, 1...]``
            or per neuron).
        threshold: firing threshold ``theta``.
        surrogate: spike function used when a gradient is needed (Heaviside forward).
        detach_reset: if True the reset term ``theta * s_t`` passes no gradient.

    Returns:
        ``(spikes, v_next)``, both shaped like ``current``; spikes are 0/1 in ``current.dtype``.
    """
    if v is None:
        u = current
    elif isinstance(tau, torch.Tensor):
        u = torch.addcmul(current, tau, v)
    else:
        u = current + tau * v
    if torch.is_grad_enabled() and u.requires_grad:
        spikes = surrogate(u - threshold)
        reset = spikes.detach() if detach_reset else spikes
    else:
        spikes = reset = heaviside(u - threshold)
    return spikes, u - threshold * reset


def safe_cosine(a: torch.Tensor, b: torch.Tensor, feature_dims: int = 1) -> torch.Tensor:
    """Cosine similarity over the last ``feature_dims`` dims, kept as size-1 dims for broadcasting.

    Defined as 0 where either vector is zero, with finite values in forward and backward (the
    norm product is clamped, never square-rooted at 0). ``feature_dims=0`` compares element-wise
    (then the cosine is the sign agreement of the two values).
    """
    dims = tuple(range(-feature_dims, 0))
    if dims:
        dot = (a * b).sum(dims, keepdim=True)
        na = (a * a).sum(dims, keepdim=True)
        nb = (b * b).sum(dims, keepdim=True)
    else:
        dot, na, nb = a * b, a * a, b * b
    return dot * torch.rsqrt(torch.clamp_min(na * nb, _COS_EPS))


def adaptive_tau(
    psi: torch.Tensor,
    psi_prev: torch.Tensor,
    tau_min: float = 0.1,
    tau_max: float = 0.9,
    beta: float = 5.0,
    feature_dims: int = 1,
    cos_center: float = 0.0,
) -> torch.Tensor:
    """Leak factor from the similarity of consecutive features (paper eq. 15, centred at ``cos_center``).

    Args:
        psi: the layer's feature at this step (one of ``PSI_READINGS``), ``[*B, *F]``.
        psi_prev: the same feature one step earlier; zeros at episode start, where cos is 0 and
            tau is ``LIFParameters.fresh_tau`` (``(tau_min + tau_max) / 2`` for ``cos_center = 0``).
        feature_dims: how many trailing dims one cosine spans (1 for a linear layer's ``[*B, H]``,
            3 for a conv map ``[*B, C, H, W]``, 2 for one tau per channel).

    Returns:
        tau with the feature dims kept as size 1, e.g. ``[*B, 1]``; broadcasts against ``psi``.
    """
    cos = safe_cosine(psi, psi_prev, feature_dims)
    if cos_center:
        cos = cos - cos_center
    return tau_min + (tau_max - tau_min) * torch.sigmoid(beta * cos)


def check_tau_range(tau_min: float, tau_max: float) -> None:
    """Raise ``ValueError`` unless ``0 <= tau_min <= tau_max <= 1``."""
    if not (0.0 <= tau_min <= 1.0 and 0.0 <= tau_max <= 1.0):
        raise ValueError(f"tau_min={tau_min} and tau_max={tau_max} must both lie in [0, 1]")
    if tau_min > tau_max:
        raise ValueError(f"tau_min={tau_min} must not exceed tau_max={tau_max}")
