"""A whole core's step in one call: the acting step (no autograd) and the training step (one
autograd node) of a core whose synapses are ``nn.Linear`` or ``nn.Conv2d`` and whose read-out is
``nn.Linear``, on the kernel of ``csrc/stack.cpp``. ``LIFCore`` picks these where its backend
allows; the per-layer composition is the definition they are tested against.
"""

from __future__ import annotations

import torch

from . import backend as _backend
from .lif import LIFParameters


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


def synapse_geometry(synapses) -> tuple[int, ...]:
    """The kernel's per-layer synapse description: (stride h, stride w, padding h, padding w) of each
    ``Conv2d``, ``(0, 0, 0, 0)`` for each ``Linear`` (its input flattened to ``[N, K]`` first)."""
    geom = []
    for m in synapses:
        geom += [*m.stride, *m.padding] if isinstance(m, torch.nn.Conv2d) else [0, 0, 0, 0]
    return tuple(geom)


def fused_stack_step(x, synapses, readout, v, psi, init, groups, geometry, time_steps: int, params: LIFParameters,
                     synapse_mode: int):
    """A whole core's acting step in one C++ call: linear/conv synapses, no autograd (caller checked).

    Same math as ``LIFCore`` composing ``fused_layer_step``; saves the per-layer Python and dispatch
    overhead of a decision. ``geometry``: ``synapse_geometry(synapses)``. Conv synapses and the first
    synapse run ``at::conv2d`` / ``at::linear`` (what the modules run); the linear ones that see
    spikes run with ``synapse_mode`` (``backend.SYNAPSE_MODE``: event-driven where
    the cost model says it is cheaper, equal to the dense matmul up to float rounding).
    ``v`` / ``psi``: one entry per layer, None where fresh (``psi`` is ignored for a fixed leak).
    Returns ``(output, v_next per layer, feature per layer)`` (the feature: the next psi, ``params.psi``).
    """
    w, b, rw, rb = _linear_params(synapses, readout)
    out, v_next, _, feature, _, _ = _backend._EXT.stack_forward(x, w, b, rw, rb, v, psi, init, groups, geometry,
                                                                 time_steps, *params.kernel_args, synapse_mode, False)
    return out, v_next, feature


def _pack(x, w, b, rw, rb, v, psi, init) -> tuple:
    """The training step's autograd inputs, flat (autograd.Function takes tensors one by one)."""
    return (x, *w, *b, rw, rb, *v, *psi, init)


def _unpack(n: int, flat: tuple) -> tuple:
    """Inverse of ``_pack``: ``(x, w[n], b[n], rw, rb, v[n], psi[n], init)``."""
    x, rest = flat[0], flat[1:]
    w, b = list(rest[:n]), list(rest[n:2 * n])
    rw, rb = rest[2 * n], rest[2 * n + 1]
    v, psi, init = list(rest[2 * n + 2:3 * n + 2]), list(rest[3 * n + 2:4 * n + 2]), rest[4 * n + 2]
    return x, w, b, rw, rb, v, psi, init


class _FusedStackStep(torch.autograd.Function):
    """A whole core's step (time_steps = 1) as one autograd node: forward and backward in C++.

    Inputs after ``meta``: ``_pack``'s order (None where absent). Outputs: out, v_next[L], feature[L] (the
    next psi: the current itself for the legacy reading, differentiable; another reading's, constant).
    """

    @staticmethod
    def forward(ctx, meta, *flat):
        n, groups, geometry, params, kind, alpha = meta
        x, w, b, rw, rb, v, psi, init = _unpack(n, flat)
        out, v_next, cur, feature, spikes, stats = _backend._EXT.stack_forward(
            x, w, b, rw, rb, v, psi, init, groups, geometry, 1, *params.kernel_args, _backend.SYNAPSE_MODE["dense"],
            True)
        ctx.meta, ctx.has_rb = meta, rb is not None
        optional = (*v, *psi, init, rw)  # saved as placeholders where absent
        ctx.present = [t is not None for t in optional]
        ctx.save_for_backward(x, *w, *[torch.empty(0) if t is None else t for t in optional], *cur, *spikes, *stats)
        ctx.set_materialize_grads(False)
        if not params.psi_has_grad:
            feature = [f.clone() if f.data_ptr() == x.data_ptr() else f for f in feature]  # an output is not an input
            ctx.mark_non_differentiable(*feature)
        return (out, *v_next, *feature)

    @staticmethod
    def backward(ctx, grad_out, *grads):
        n, groups, geometry, params, kind, alpha = ctx.meta
        saved = ctx.saved_tensors  # x, w[n], v[n], psi[n], init, rw, current[n], spikes[n], stats[n]
        x, w = saved[0], list(saved[1:1 + n])
        optional = [t if present else None for t, present in zip(saved[1 + n:3 + 3 * n], ctx.present)]
        v, psi, init, rw = optional[:n], optional[n:2 * n], optional[2 * n], optional[2 * n + 1]
        cur, spikes, stats = (list(saved[3 + 3 * n + i * n:3 + 3 * n + (i + 1) * n]) for i in range(3))
        need = _unpack(n, ctx.needs_input_grad[1:])  # the same layout, as booleans
        need_x, _, need_b, _, need_rb, need_v, need_psi, _ = need
        dx, dw, db, drw, drb, dv, dpsi = _backend._EXT.stack_backward(
            grad_out, list(grads[:n]), list(grads[n:2 * n]), x, w, rw, v, psi, init, cur, spikes, stats, groups,
            geometry, *params.kernel_args, kind, alpha, need_x, need_b, ctx.has_rb and need_rb, any(need_v),
            any(need_psi))
        grads_in = _pack(dx, dw, db, drw if rw is not None else None, drb, dv, dpsi, None)
        return (None, *grads_in)


def fused_stack_train_step(x, synapses, readout, v, psi, init, groups, geometry, params: LIFParameters, kind: int,
                           alpha: float):
    """A whole core's step with autograd as one node (time_steps = 1, linear/conv synapses; caller checked).

    Same math as ``LIFCore`` composing ``fused_layer_step`` and the synapse modules (every synapse
    runs ``at::linear`` / ``at::conv2d``), without the per-layer Python and autograd nodes.
    ``v`` / ``psi``: one entry per layer, None where fresh (``psi`` ignored for a fixed leak).
    Returns ``(output, v_next per layer, feature per layer)``.
    """
    n = len(synapses)
    w, b, rw, rb = _linear_params(synapses, readout)
    psi = psi if params.adaptive else [None] * n
    res = _FusedStackStep.apply((n, groups, geometry, params, kind, alpha), *_pack(x, w, b, rw, rb, v, psi, init))
    return res[0], list(res[1:1 + n]), list(res[1 + n:])
