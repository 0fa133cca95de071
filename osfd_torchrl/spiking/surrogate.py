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


class _Spike(torch.autograd.Function):
    """Heaviside forward; ``backward`` multiplies by the subclass's ``grad(x, alpha)``."""

    generate_vmap_rule = True

    @staticmethod
    def forward(x: torch.Tensor, alpha: float) -> torch.Tensor:
        return heaviside(x)

    @staticmethod
    def setup_context(ctx, inputs, output):
        x, alpha = inputs
        ctx.save_for_backward(x)
        ctx.alpha = alpha

    @classmethod
    def backward(cls, ctx, grad_output):
        (x,) = ctx.saved_tensors
        return grad_output * cls.grad(x, ctx.alpha), None


class _ATanSpike(_Spike):
    @staticmethod
    def grad(x: torch.Tensor, alpha: float) -> torch.Tensor:
        return (alpha / 2) / (1 + (math.pi / 2 * alpha * x).square())


class _SigmoidSpike(_Spike):
    @staticmethod
    def grad(x: torch.Tensor, alpha: float) -> torch.Tensor:
        sg = torch.sigmoid(alpha * x)
        return alpha * sg * (1 - sg)


def atan_spike(x: torch.Tensor, alpha: float = 2.0) -> torch.Tensor:
    """Heaviside forward; backward ``(alpha/2) / (1 + (pi/2 * alpha * x)^2)`` (SpikingJelly's ATan)."""
    return _ATanSpike.apply(x, alpha)


def sigmoid_spike(x: torch.Tensor, alpha: float = 4.0) -> torch.Tensor:
    """Heaviside forward; backward ``alpha * sig(alpha x) * (1 - sig(alpha x))``."""
    return _SigmoidSpike.apply(x, alpha)


class Surrogate:
    """A spike function with a fixed ``alpha``, usable as ``surrogate=ATan()``."""

    _fn: type[_Spike]
    default_alpha: float

    def __init__(self, alpha: float | None = None) -> None:
        self.alpha = float(self.default_alpha if alpha is None else alpha)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self._fn.apply(x, self.alpha)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(alpha={self.alpha})"


class ATan(Surrogate):
    """ATan surrogate, alpha 2 by default."""

    _fn, default_alpha = _ATanSpike, 2.0


class Sigmoid(Surrogate):
    """Sigmoid surrogate, alpha 4 by default."""

    _fn, default_alpha = _SigmoidSpike, 4.0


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
