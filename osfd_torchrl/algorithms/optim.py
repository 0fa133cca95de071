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
