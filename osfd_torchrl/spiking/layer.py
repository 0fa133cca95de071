"""One layer's step as the core runs it: leak (fixed or adaptive), charge, spike, soft reset.

``reference_layer_step`` composes the functions of ``lif.py``; it is the definition.
``fused_layer_step`` runs the same math as one C++ kernel (``csrc/layer_step.cpp``): one pass over the
data instead of ~15 element-wise kernels, an analytic backward instead of ~25 autograd nodes; tests
check both against the reference. Which one runs is chosen in ``backend.py``.
"""

from __future__ import annotations

import torch

from . import backend as _backend
from .lif import LIFParameters, adaptive_tau, lif_step
from .surrogate import SpikeFn


def reference_layer_step(
    c: torch.Tensor,
    v: torch.Tensor | None,
    psi_prev: torch.Tensor | None,
    init: torch.Tensor | None,
    params: LIFParameters,
    surrogate: SpikeFn,
    feature_dims: int,
    psi: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The layer step on ``c: [N, *F]``, returning ``(spikes, v_next)``.

    Args:
        c: synaptic current; v: carried membrane or None (fresh); psi_prev: the previous step's
            feature or None (adaptive leak only).
        init: bool ``[N]`` / ``[N, 1]`` or None; True where a step-mode episode starts: the carried
            membrane and the previous feature count as zero there (so the cosine is 0).
        feature_dims: trailing dims one cosine spans (all of the feature, or all but the channel dim).
        psi: this step's feature ``[N, *P]`` (``params.psi``'s reading); None means ``c`` itself.
            Readings other than the legacy one reach tau detached (see ``PSI_READINGS``).
    """
    keep = None if init is None else (~init).to(c.dtype).reshape(init.shape[0], *([1] * (c.dim() - 1)))
    p = params
    if not p.adaptive:
        tau = p.tau
    elif psi_prev is None:  # fresh start: cos = 0 by definition
        tau = p.fresh_tau
    else:  # a zeroed previous feature gives cos = 0 exactly, in value and gradient
        f = c if psi is None else psi
        if not p.psi_has_grad:
            f, psi_prev = f.detach(), psi_prev.detach()
        prev = psi_prev if keep is None else psi_prev * keep.reshape(keep.shape[0], *([1] * (f.dim() - 1)))
        tau = adaptive_tau(f, prev, p.tau_min, p.tau_max, p.beta, feature_dims, p.cos_center)
        if tau.dim() != c.dim():  # a feature of another rank than c (the input reading): one tau per sample
            tau = tau.reshape(tau.shape[0], *([1] * (c.dim() - 1)))
    tau_eff = tau if keep is None else keep * tau
    return lif_step(c, v, tau_eff, p.threshold, surrogate, p.detach_reset)


class _FusedLayerStep(torch.autograd.Function):
    @staticmethod
    def forward(ctx, c, v, psi, feature, init, groups, params: LIFParameters, kind: int, alpha: float):
        s, v_next, stats = _backend._EXT.lif_forward(c, v, psi, feature, init, groups, *params.kernel_args, True)
        ctx.save_for_backward(c, v, psi, init, stats)
        ctx.groups, ctx.params, ctx.kind, ctx.alpha = groups, params, kind, alpha
        return s, v_next

    @staticmethod
    def backward(ctx, grad_s, grad_v):
        c, v, psi, init, stats = ctx.saved_tensors
        need_dv, need_dpsi = ctx.needs_input_grad[1], ctx.needs_input_grad[2]
        dc, dv, dpsi = _backend._EXT.lif_backward(grad_s, grad_v, c, v, psi, init, stats, ctx.groups,
                                                  *ctx.params.kernel_args, ctx.kind, ctx.alpha, need_dv, need_dpsi)
        return dc, (dv if need_dv else None), (dpsi if need_dpsi else None), None, None, None, None, None, None


def fused_layer_step(c, v, psi_prev, init, groups: int, params: LIFParameters, kind: int, alpha: float,
                     psi: torch.Tensor | None = None):
    """The fused kernel (caller checked ``backend.can_fuse``); ``groups`` = leak groups per sample;
    ``psi``: this step's feature where it is not ``c`` (detached: only the legacy reading is ``c``)."""
    if psi is not None:
        psi = psi.detach()
        psi_prev = None if psi_prev is None else psi_prev.detach()
    if torch.is_grad_enabled() and (c.requires_grad or (v is not None and v.requires_grad)
                                    or (psi_prev is not None and psi_prev.requires_grad)):
        return _FusedLayerStep.apply(c, v, psi_prev, psi, init, groups, params, kind, alpha)
    s, v_next, _ = _backend._EXT.lif_forward(c, v, psi_prev, psi, init, groups, *params.kernel_args, False)
    return s, v_next


def layer_step(
    c: torch.Tensor,
    v: torch.Tensor | None,
    psi_prev: torch.Tensor | None,
    init: torch.Tensor | None,
    params: LIFParameters,
    surrogate: SpikeFn,
    feature_dims: int,
    psi: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``reference_layer_step``, through the fused kernel where the inputs allow it (``backend="auto"``)."""
    kind = _backend.surrogate_kind(surrogate)
    f = c if psi is None else psi
    same = (v is None or (v.shape == c.shape and not _backend._is_wrapped(v))) and all(
        t is None or (t.shape == f.shape and not _backend._is_wrapped(t)) for t in (psi_prev, psi))
    if kind is not None and same and _backend.can_fuse(c) and (psi is None or _backend.can_fuse(psi)):
        per_group = f.shape[f.dim() - feature_dims:].numel() if f.dim() > 1 else 1
        groups = f.shape[1:].numel() // max(1, per_group) if f.dim() > 1 else 1
        return fused_layer_step(c, v, psi_prev, init, groups, params, kind, surrogate.alpha, psi)
    return reference_layer_step(c, v, psi_prev, init, params, surrogate, feature_dims, psi)
