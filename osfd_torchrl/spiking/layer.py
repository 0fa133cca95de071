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
_EVENT = os.environ.get("OSFD_EVENT", "1") != "0"
_SURROGATE_KIND = {ATan: 0, Sigmoid: 1}
_is_wrapped = getattr(torch._C._functorch, "is_functorch_wrapped_tensor", None)


def set_fused(enabled: bool) -> bool:
    """Switch the fused kernel on or off for this process; returns the previous setting."""
    global _FUSED
    previous, _FUSED = _FUSED, bool(enabled)
    return previous


def set_event_synapses(enabled: bool) -> bool:
    """Let the one-call acting step sum the weights of active inputs where that is cheaper than a
    dense matmul (spiking inputs, batch >= 8); returns the previous setting. Off (or
    ``OSFD_EVENT=0``): every synapse runs ``at::linear``, bit for bit what the layer-by-layer path gives."""
    global _EVENT
    previous, _EVENT = _EVENT, bool(enabled)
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


def _linear_params(layers) -> tuple[list, list]:
    """Weights and biases of ``nn.Linear`` layers as they are now: ``_parameters`` directly (fast), or
    the attributes while a functional call (``TensorDictParams.to_module``) has swapped them out."""
    weights, biases = [], []
    for m in layers:
        p = m._parameters
        w = p.get("weight")
        if w is None:
            w, bias = m.weight, m.bias
        else:
            bias = p.get("bias")
        weights.append(w)
        biases.append(bias)
    return weights, biases


def fused_stack_step(x, synapses, readout, v, psi, init, groups, time_steps: int, cfg: LeakConfig):
    """A whole core's acting step in one C++ call: linear synapses, no autograd (caller checked).

    Same math as ``LIFCore._decide`` composing ``fused_layer_step``; saves the per-layer Python and
    dispatch overhead of a batch-1 decision. The first synapse runs ``at::linear`` (what
    ``nn.Linear`` runs); the ones that see spikes run event-driven where that is cheaper (see
    ``set_event_synapses``), equal to the dense matmul up to float rounding.
    ``v`` / ``psi``: one entry per layer, None where fresh (``psi`` is ignored for a fixed leak).
    Returns ``(output, v_next per layer, current per layer)``.
    """
    w, b = _linear_params(synapses)
    rw, rb = (None, None) if readout is None else _linear_params((readout,))
    res = _EXT.stack_forward(x, w, b, None if rw is None else rw[0], None if rb is None else rb[0],
                             v, psi, init, groups, time_steps, *cfg.kernel_args, _EVENT)
    n = len(w)
    return res[0], res[1:1 + n], res[1 + n:]


class _FusedStackStep(torch.autograd.Function):
    """A whole linear core's step (time_steps = 1) as one autograd node: forward and backward in C++.

    Inputs after ``meta``: x, weights[L], biases[L], readout weight, readout bias, v[L], psi[L], init
    (None where absent). Outputs: out, v_next[L], current[L].
    """

    @staticmethod
    def forward(ctx, meta, x, *tensors):
        n, groups, cfg, kind, alpha = meta
        w, b = list(tensors[:n]), list(tensors[n:2 * n])
        rw, rb = tensors[2 * n], tensors[2 * n + 1]
        v, psi, init = list(tensors[2 * n + 2:3 * n + 2]), list(tensors[3 * n + 2:4 * n + 2]), tensors[4 * n + 2]
        res = _EXT.stack_train_forward(x, w, b, rw, rb, v, psi, init, groups, *cfg.kernel_args)
        out, v_next, cur = res[0], res[1:1 + n], res[1 + n:1 + 2 * n]
        spikes, stats = res[1 + 2 * n:1 + 3 * n], res[1 + 3 * n:1 + 4 * n]
        ctx.meta, ctx.has_rb = meta, rb is not None
        optional = (*v, *psi, init, rw)  # saved as placeholders where absent
        ctx.present = [t is not None for t in optional]
        ctx.save_for_backward(x, *w, *[torch.empty(0) if t is None else t for t in optional], *cur, *spikes, *stats)
        ctx.set_materialize_grads(False)
        return (out, *v_next, *cur)

    @staticmethod
    def backward(ctx, grad_out, *grads):
        n, groups, cfg, kind, alpha = ctx.meta
        saved = ctx.saved_tensors  # x, w[n], v[n], psi[n], init, rw, current[n], spikes[n], stats[n]
        x, w = saved[0], list(saved[1:1 + n])
        optional = [t if present else None for t, present in zip(saved[1 + n:3 + 3 * n], ctx.present)]
        v, psi, init, rw = optional[:n], optional[n:2 * n], optional[2 * n], optional[2 * n + 1]
        cur, spikes, stats = (list(saved[3 + 3 * n + i * n:3 + 3 * n + (i + 1) * n]) for i in range(3))
        need = ctx.needs_input_grad  # (meta, x, w[n], b[n], rw, rb, v[n], psi[n], init)
        res = _EXT.stack_backward(
            grad_out, list(grads[:n]), list(grads[n:2 * n]), x, w, rw, v, psi, init, cur, spikes, stats, groups,
            cfg.adaptive, cfg.tau_min, cfg.tau_max, cfg.beta, cfg.threshold, kind, alpha, cfg.detach_reset,
            need[1], [need[2 + n + i] for i in range(n)], ctx.has_rb and need[3 + 2 * n],
            any(need[4 + 2 * n:4 + 3 * n]), any(need[4 + 3 * n:4 + 4 * n]),
        )
        dx, dw, db = res[0], res[1:1 + n], res[1 + n:1 + 2 * n]
        drw, drb = res[1 + 2 * n], res[2 + 2 * n]
        dv, dpsi = res[3 + 2 * n:3 + 3 * n], res[3 + 3 * n:3 + 4 * n]
        return (None, dx, *dw, *db, drw if rw is not None else None, drb, *dv, *dpsi, None)


def fused_stack_train_step(x, synapses, readout, v, psi, init, groups, cfg: LeakConfig, kind: int, alpha: float):
    """A whole core's step with autograd as one node (time_steps = 1, linear synapses; caller checked).

    Same math as ``LIFCore._decide`` composing ``fused_layer_step`` and ``nn.Linear`` (every synapse
    runs ``at::linear``), without the per-layer Python and autograd nodes. ``v`` / ``psi``: one entry
    per layer, None where fresh (``psi`` ignored for a fixed leak). Returns ``(output, v_next per
    layer, current per layer)``.
    """
    n = len(synapses)
    w, b = _linear_params(synapses)
    rw, rb = ([None], [None]) if readout is None else _linear_params((readout,))
    psi = psi if cfg.adaptive else [None] * n
    res = _FusedStackStep.apply((n, groups, cfg, kind, alpha), x, *w, *b, rw[0], rb[0], *v, *psi, init)
    return res[0], list(res[1:1 + n]), list(res[1 + n:])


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
