"""A whole core's step in one call: the acting step (no autograd) and the training step (one
autograd node) of a core whose synapses and read-out are ``nn.Linear``, on the kernel of
``layer.py``. ``LIFCore._decide`` picks these where it can; the per-layer composition is the
definition they are tested against.
"""

from __future__ import annotations

import os

import torch

from . import layer as _layer
from .layer import LeakConfig

_EVENT = os.environ.get("OSFD_EVENT", "1") != "0"


def set_event_synapses(enabled: bool) -> bool:
    """Let the one-call acting step sum the weights of active inputs where that is cheaper than a
    dense matmul (spiking inputs, batch >= 8); returns the previous setting. Off (or
    ``OSFD_EVENT=0``): every synapse runs ``at::linear``, bit for bit what the layer-by-layer path gives."""
    global _EVENT
    previous, _EVENT = _EVENT, bool(enabled)
    return previous


def _linear_params(synapses, readout) -> tuple[list, list, torch.Tensor | None, torch.Tensor | None]:
    """Weights and biases of the synapses, then the read-out's (None without one), as they are now:
    ``_parameters`` directly (fast), or the attributes while a functional call
    (``TensorDictParams.to_module``) has swapped them out."""
    weights, biases = [], []
    for m in (*synapses, *([] if readout is None else [readout])):
        p = m._parameters
        w = p.get("weight")
        if w is None:
            w, bias = m.weight, m.bias
        else:
            bias = p.get("bias")
        weights.append(w)
        biases.append(bias)
    if readout is None:
        return weights, biases, None, None
    return weights[:-1], biases[:-1], weights[-1], biases[-1]


def fused_stack_step(x, synapses, readout, v, psi, init, groups, time_steps: int, cfg: LeakConfig):
    """A whole core's acting step in one C++ call: linear synapses, no autograd (caller checked).

    Same math as ``LIFCore._decide`` composing ``fused_layer_step``; saves the per-layer Python and
    dispatch overhead of a batch-1 decision. The first synapse runs ``at::linear`` (what
    ``nn.Linear`` runs); the ones that see spikes run event-driven where that is cheaper (see
    ``set_event_synapses``), equal to the dense matmul up to float rounding.
    ``v`` / ``psi``: one entry per layer, None where fresh (``psi`` is ignored for a fixed leak).
    Returns ``(output, v_next per layer, current per layer)``.
    """
    w, b, rw, rb = _linear_params(synapses, readout)
    res = _layer._EXT.stack_forward(x, w, b, rw, rb, v, psi, init, groups, time_steps, *cfg.kernel_args,
                                    _EVENT, False)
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
        res = _layer._EXT.stack_forward(x, w, b, rw, rb, v, psi, init, groups, 1, *cfg.kernel_args, False, True)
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
        res = _layer._EXT.stack_backward(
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
    w, b, rw, rb = _linear_params(synapses, readout)
    psi = psi if cfg.adaptive else [None] * n
    res = _FusedStackStep.apply((n, groups, cfg, kind, alpha), x, *w, *b, rw, rb, *v, *psi, init)
    return res[0], list(res[1:1 + n]), list(res[1 + n:])
