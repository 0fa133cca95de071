"""The keys a native batched env writes itself instead of running ``InitTracker``, ``StepCounter`` and
``RewardSum`` per step (the maze, Pac-Man and gymnasium batched envs), and its done flags: one
definition of their specs for all of them."""

from __future__ import annotations

import numpy as np
import torch
from torchrl.data import Bounded, Categorical, Composite, TensorSpec, Unbounded


def flag_spec(batch_size: torch.Size, device) -> Categorical:
    """A bool ``[*B, 1]`` flag (``done``, ``is_init``, ``success``, ...)."""
    return Categorical(2, (*batch_size, 1), dtype=torch.bool, device=device)


def counter_specs(batch_size: torch.Size, device) -> dict[str, TensorSpec]:
    """``is_init``, ``step_count`` (int64) and ``episode_reward`` (float32), each ``[*B, 1]``."""
    return {"is_init": flag_spec(batch_size, device),
            "step_count": Bounded(0, np.iinfo(np.int64).max, (*batch_size, 1), dtype=torch.int64, device=device),
            "episode_reward": Unbounded((*batch_size, 1), dtype=torch.float32, device=device)}


def done_spec(batch_size: torch.Size, device) -> Composite:
    """``done``, ``terminated``, ``truncated``."""
    return Composite(done=flag_spec(batch_size, device), terminated=flag_spec(batch_size, device),
                     truncated=flag_spec(batch_size, device), shape=batch_size, device=device)
