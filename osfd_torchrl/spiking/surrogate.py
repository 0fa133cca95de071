"""Surrogate spike functions: Heaviside forward, smooth derivative backward.

Each surrogate is a ``torch.autograd.Function`` with ``generate_vmap_rule = True`` so that the
spiking core runs under ``torch.vmap`` (TorchRL's GAE calls value networks that way).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F

SpikeFn = Callable[[torch.Tensor], torch.Tensor]


def heaviside(x: torch.Tensor) -> torch.Tensor:
    """Strict step ``1.0 where x > 0 else 0.0`` in the dtype of ``x`` (no gradient).

    ``sign(threshold(x, 0, 0))`` is used rather than ``(x > 0).to(x.dtype)``: the comparison and
    the bool cast are two slow kernels on CPU, this is two fast element-wise ones.
    """
    return torch.sign(F.threshold(x, 0.0, 0.0))


class _ATanSpike(torch.autograd.Function):
    generate_vmap_rule = True

    @staticmethod
    def forward(x: torch.Tensor, alpha: float) -> torch.Tensor:
        return heaviside(x)

    @staticmethod
    def setup_context(ctx, inputs, output):
        x, alpha = inputs
        ctx.save_for_backward(x)
        ctx.alpha = alpha

    @staticmethod
    def backward(ctx, grad_output):
        (x,) = ctx.saved_tensors
        alpha = ctx.alpha
        grad = (alpha / 2) / (1 + (math.pi / 2 * alpha * x).square())
        return grad_output * grad, None


class _SigmoidSpike(torch.autograd.Function):
    generate_vmap_rule = True

    @staticmethod
    def forward(x: torch.Tensor, alpha: float) -> torch.Tensor:
        return heaviside(x)

    @staticmethod
    def setup_context(ctx, inputs, output):
        x, alpha = inputs
        ctx.save_for_backward(x)
        ctx.alpha = alpha

    @staticmethod
    def backward(ctx, grad_output):
        (x,) = ctx.saved_tensors
        alpha = ctx.alpha
        sg = torch.sigmoid(alpha * x)
        return grad_output * (alpha * sg * (1 - sg)), None


def atan_spike(x: torch.Tensor, alpha: float = 2.0) -> torch.Tensor:
    """Heaviside forward; backward ``(alpha/2) / (1 + (pi/2 * alpha * x)^2)`` (SpikingJelly's ATan)."""
    return _ATanSpike.apply(x, alpha)


def sigmoid_spike(x: torch.Tensor, alpha: float = 4.0) -> torch.Tensor:
    """Heaviside forward; backward ``alpha * sig(alpha x) * (1 - sig(alpha x))``."""
    return _SigmoidSpike.apply(x, alpha)


class ATan:
    """ATan surrogate with a fixed ``alpha`` (default 2), usable as ``surrogate=ATan()``."""

    def __init__(self, alpha: float = 2.0) -> None:
        self.alpha = float(alpha)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return _ATanSpike.apply(x, self.alpha)

    def __repr__(self) -> str:
        return f"ATan(alpha={self.alpha})"


class Sigmoid:
    """Sigmoid surrogate with a fixed ``alpha`` (default 4), usable as ``surrogate=Sigmoid()``."""

    def __init__(self, alpha: float = 4.0) -> None:
        self.alpha = float(alpha)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return _SigmoidSpike.apply(x, self.alpha)

    def __repr__(self) -> str:
        return f"Sigmoid(alpha={self.alpha})"


SURROGATES: dict[str, type] = {"atan": ATan, "sigmoid": Sigmoid}


def get_surrogate(surrogate: str | SpikeFn, alpha: float | None = None) -> SpikeFn:
    """Return a spike function from a name (``"atan"``, ``"sigmoid"``) or pass a callable through."""
    if callable(surrogate):
        return surrogate
    try:
        cls = SURROGATES[surrogate]
    except KeyError:
        raise ValueError(
            f"unknown surrogate {surrogate!r}; expected one of {sorted(SURROGATES)} or a callable"
        ) from None
    return cls() if alpha is None else cls(alpha)
