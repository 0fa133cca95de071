"""NaN / inf guards for the learners (``check_finite``, on in ``python -m osfd_torchrl.train``).

A NaN observation does not show in a spiking network's output (``NaN >= threshold`` is false, so the
layer stays silent and Q stays finite) while every gradient through it turns NaN and the carried
membrane stays NaN until the episode resets. So the learners check what they are handed and what
they compute, and stop at the first non-finite value with a ``NonFiniteError`` naming the key and
the frame (a collected batch) or the update (a loss, a gradient norm).

Cheap by construction, on tensors already there: one sum per floating-point leaf of a collected
batch (a finite sum proves every element finite; only a non-finite sum pays for locating the value),
one scalar read per loss and per gradient norm.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from ..errors import NonFiniteError

# reported first when several keys are bad: what the env wrote is the cause, what the network wrote the effect
_FIRST = ("observation", ("next", "observation"), ("next", "reward"))


def _float_leaves(data: TensorDictBase) -> list[tuple[object, torch.Tensor]]:
    leaves = [(k, v) for k, v in data.items(include_nested=True, leaves_only=True)
              if isinstance(v, torch.Tensor) and v.is_floating_point()]
    rank = {k: i for i, k in enumerate(_FIRST)}
    return sorted(leaves, key=lambda kv: rank.get(kv[0], len(rank)))


def check_batch(data: TensorDictBase, frames: int) -> None:
    """Raise ``NonFiniteError`` if a floating-point entry of the collected ``data`` is NaN or inf.

    ``frames`` is the frame counter after this batch (the batch holds frames ``frames - numel + 1 ..
    frames``; time is the last batch dim, as the collectors write it). The message names the key and
    the frame where a non-finite value first appears (the env's keys win a tie: they are the cause),
    with its batch index.
    """
    leaves = _float_leaves(data)
    if math.isfinite(sum(v.sum().item() for _, v in leaves)):  # the common case: one pass, no allocation
        return
    found = []
    for rank, (key, value) in enumerate(leaves):
        bad = ~torch.isfinite(value)
        if bad.any():  # else: finite, its float32 sum overflowed
            per_step = bad.reshape(*data.shape, -1).any(-1).movedim(-1, 0).reshape(-1)  # in collection order
            found.append((int(per_step.nonzero()[0]), rank, key, value))
    if not found:
        return
    pos, _, key, value = min(found, key=lambda f: f[:2])
    rows = data.shape[:-1]  # envs stepped together
    step, row = divmod(pos, math.prod(rows))
    idx = []
    for size in reversed(rows):
        row, i = divmod(row, size)
        idx.insert(0, i)
    first = frames - data.numel() + 1
    nan, inf = int(value.isnan().sum()), int(value.isinf().sum())
    raise NonFiniteError(
        f"non-finite {_name(key)} at frame {first + pos} (batch index {[*idx, step]} of the batch of frames "
        f"{first}..{frames}; {nan} NaN, {inf} inf in it); check_finite=false skips this check")


def check_loss(losses: dict[str, torch.Tensor], update: int, frames: int) -> None:
    """Raise ``NonFiniteError`` naming the first non-finite loss term, before ``backward`` runs."""
    for key, value in losses.items():
        v = value.item()
        if not math.isfinite(v):
            raise NonFiniteError(f"non-finite {key}={v} at update {update} (frame {frames}), before backward; "
                                 "check_finite=false skips this check")


def check_grad_norm(norm: torch.Tensor, update: int, frames: int) -> None:
    """Raise ``NonFiniteError`` if the gradient norm (``clip_grad_norm_``'s return) is NaN or inf.

    A finite loss can still have non-finite gradients (a surrogate at an extreme membrane, a NaN in
    a stored state the loss does not read out); the optimizer step has not run yet.
    """
    v = norm.item()
    if not math.isfinite(v):
        raise NonFiniteError(f"non-finite gradient norm={v} at update {update} (frame {frames}), before the "
                             "optimizer step; check_finite=false skips this check")


def _name(key) -> str:
    return repr(key) if isinstance(key, tuple) else repr(str(key))
