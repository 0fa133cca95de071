"""One layer's step as the core runs it: leak (fixed or adaptive), charge, spike, soft reset.

``reference_layer_step`` composes the functions of ``lif.py``; it is the definition. Where it can,
``LIFCore`` runs the same math as one fused C++ kernel (``_lif_kernel.cpp``, built on first use by
torch's extension loader and cached): float32 CPU tensors outside ``torch.vmap`` / ``torch.compile``,
ATan or sigmoid surrogate. One pass over the data replaces ~15 element-wise kernels, and an analytic
backward replaces ~25 autograd nodes; tests check both against the reference. ``OSFD_FUSED=0`` in the
environment (or ``set_fused(False)``) always uses the reference.
"""

from __future__ import annotations

import os
import threading
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import torch

from .lif import lif_step, safe_cosine
from .surrogate import ATan, Sigmoid, SpikeFn


@dataclass(frozen=True)
class LeakConfig:
    """Per-layer constants of the neuron."""

    threshold: float = 1.0
    tau: float = 0.5  # fixed leak (ignored when adaptive)
    adaptive: bool = False
    tau_min: float = 0.1
    tau_max: float = 0.9
    beta: float = 5.0
    detach_reset: bool = False

    @cached_property
    def kernel_args(self) -> tuple:
        """The leak arguments of the kernel's forward entry points, in their order."""
        return (self.tau, self.adaptive, self.tau_min, self.tau_max, self.beta, self.threshold)


def reference_layer_step(
    c: torch.Tensor,
    v: torch.Tensor | None,
    psi_prev: torch.Tensor | None,
    init: torch.Tensor | None,
    cfg: LeakConfig,
    surrogate: SpikeFn,
    feature_dims: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The layer step on ``c: [N, *F]``, returning ``(spikes, v_next)``.

    Args:
        c: synaptic current; v: carried membrane or None (fresh); psi_prev: previous current or
            None (adaptive leak only).
        init: bool ``[N]`` or None; True where a step-mode episode starts: the carried membrane
            and the cosine count as zero there (masking the cosine, not the state tensors).
        feature_dims: trailing dims one cosine spans (all of F, or all but the channel dim).
    """
    keep = None if init is None else (~init).to(c.dtype).reshape(init.shape[0], *([1] * (c.dim() - 1)))
    if not cfg.adaptive:
        tau = cfg.tau
    elif psi_prev is None:  # fresh start: cos = 0 by definition
        tau = 0.5 * (cfg.tau_min + cfg.tau_max)
    else:
        cos = safe_cosine(c, psi_prev, feature_dims)
        if keep is not None:
            cos = cos * keep
        tau = cfg.tau_min + (cfg.tau_max - cfg.tau_min) * torch.sigmoid(cfg.beta * cos)
    tau_eff = tau if keep is None else keep * tau
    return lif_step(c, v, tau_eff, cfg.threshold, surrogate, cfg.detach_reset)


# ---------------------------------------------------------------------------------- fused path
_EXT = None
_EXT_FAILED = False
_LOCK = threading.Lock()
_FUSED = os.environ.get("OSFD_FUSED", "1") != "0"
_SURROGATE_KIND = {ATan: 0, Sigmoid: 1}
_is_wrapped = getattr(torch._C._functorch, "is_functorch_wrapped_tensor", None)


def set_fused(enabled: bool) -> bool:
    """Switch the fused kernel on or off for this process; returns the previous setting."""
    global _FUSED
    previous, _FUSED = _FUSED, bool(enabled)
    return previous


def _extension():
    """Build (once per machine, cached by torch) and load the fused kernel; None if unavailable."""
    global _EXT, _EXT_FAILED
    if _EXT is not None or _EXT_FAILED:
        return _EXT
    with _LOCK:
        if _EXT is None and not _EXT_FAILED:
            try:
                from torch.utils.cpp_extension import load

                src = Path(__file__).with_name("_lif_kernel.cpp")
                # -fno-trapping-math lets GCC vectorize the branch-free spike loop
                _EXT = load("osfd_lif_kernel", [str(src)], extra_cflags=["-O3", "-fno-trapping-math"])
            except Exception as err:  # no compiler, no ninja, read-only cache...: stay correct, be slower
                _EXT_FAILED = True
                warnings.warn(f"osfd_torchrl: fused LIF kernel unavailable ({err}); using the reference "
                              "implementation", stacklevel=3)
    return _EXT


def surrogate_kind(surrogate: SpikeFn) -> int | None:
    """Kernel code of a surrogate (0 ATan, 1 sigmoid), or None when the kernel cannot run it."""
    return _SURROGATE_KIND.get(type(surrogate))


def can_fuse(x: torch.Tensor) -> bool:
    """Whether tensors like ``x`` can go through the fused kernel (checked once per forward)."""
    if not _FUSED or not x.is_cpu or x.dtype is not torch.float32:
        return False
    if _is_wrapped is None or _is_wrapped(x) or torch.compiler.is_compiling():
        return False
    return _extension() is not None


class _FusedLayerStep(torch.autograd.Function):
    @staticmethod
    def forward(ctx, c, v, psi, init, groups, cfg: LeakConfig, kind: int, alpha: float):
        s, v_next, stats = _EXT.lif_forward(c, v, psi, init, groups, *cfg.kernel_args, True)
        ctx.save_for_backward(c, v, psi, init, stats)
        ctx.groups, ctx.cfg, ctx.kind, ctx.alpha = groups, cfg, kind, alpha
        return s, v_next

    @staticmethod
    def backward(ctx, grad_s, grad_v):
        c, v, psi, init, stats = ctx.saved_tensors
        cfg = ctx.cfg
        need_dv, need_dpsi = ctx.needs_input_grad[1], ctx.needs_input_grad[2]
        dc, dv, dpsi = _EXT.lif_backward(
            grad_s, grad_v, c.contiguous(), v, psi, init, stats, ctx.groups, cfg.adaptive, cfg.tau_min,
            cfg.tau_max, cfg.beta, cfg.threshold, ctx.kind, ctx.alpha, cfg.detach_reset, need_dv, need_dpsi,
        )
        return dc, (dv if need_dv else None), (dpsi if need_dpsi else None), None, None, None, None, None


def fused_layer_step(c, v, psi_prev, init, groups: int, cfg: LeakConfig, kind: int, alpha: float):
    """The fused kernel (caller checked ``can_fuse``); ``groups`` = number of leak groups per sample."""
    if torch.is_grad_enabled() and (c.requires_grad or (v is not None and v.requires_grad)
                                    or (psi_prev is not None and psi_prev.requires_grad)):
        return _FusedLayerStep.apply(c, v, psi_prev, init, groups, cfg, kind, alpha)
    s, v_next, _ = _EXT.lif_forward(c, v, psi_prev, init, groups, *cfg.kernel_args, False)
    return s, v_next


def layer_step(
    c: torch.Tensor,
    v: torch.Tensor | None,
    psi_prev: torch.Tensor | None,
    init: torch.Tensor | None,
    cfg: LeakConfig,
    surrogate: SpikeFn,
    feature_dims: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``reference_layer_step``, through the fused kernel when the inputs allow it."""
    kind = surrogate_kind(surrogate)
    same = all(t is None or (t.shape == c.shape and not _is_wrapped(t)) for t in (v, psi_prev))
    if kind is not None and same and can_fuse(c):
        groups = c[0].numel() // max(1, c.shape[c.dim() - feature_dims:].numel()) if c.dim() > 1 else 1
        return fused_layer_step(c, v, psi_prev, init, groups, cfg, kind, surrogate.alpha)
    return reference_layer_step(c, v, psi_prev, init, cfg, surrogate, feature_dims)
