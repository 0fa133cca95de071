"""The optimizer every learner uses."""

from __future__ import annotations

import torch


def make_adam(params, **kwargs) -> torch.optim.Adam:
    """Adam with its fused kernel where torch has one for these tensors (CPU float since torch 2.4):
    one call per step instead of ~10 element-wise ops per parameter tensor; same update rule."""
    params = list(params)
    try:
        return torch.optim.Adam(params, fused=True, **kwargs)
    except (RuntimeError, ValueError):  # e.g. a device or dtype without the fused kernel
        return torch.optim.Adam(params, **kwargs)


def clip_grad_norm(params: list[torch.Tensor], max_norm: float) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_(params, max_norm, foreach=True)``, the same gradients and norm,
    without the scaling pass when it would multiply by exactly 1 on the CPU.

    PyTorch always scales (by ``min(max_norm / (norm + 1e-6), 1)``) so that a GPU never waits on the
    norm; on the CPU the comparison is free and the skipped pass is a read and write of every gradient.
    """
    norm = torch.nn.utils.get_total_norm([p.grad for p in params if p.grad is not None], foreach=True)
    if norm.device.type == "cpu" and bool(max_norm / (norm + 1e-6) >= 1.0):  # NaN compares False: scaled
        return norm
    torch.nn.utils.clip_grads_with_norm_(params, max_norm, norm, foreach=True)
    return norm
