"""Input checks shared by every model module: clear errors instead of shape crashes deep in torch."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from .td_access import IS_INIT


def check_input_shape(td: TensorDictBase, key: NestedKey, expected: Sequence[int], owner: str) -> torch.Tensor:
    """Return ``td[key]`` after checking that its per-sample (trailing) shape is ``expected``."""
    x = td.get(key, None)
    if x is None:
        raise KeyError(f"{owner}: the tensordict has no input key {key!r} (keys: {list(td.keys(True, True))})")
    got = x.shape[td.batch_dims:]
    if tuple(got) != tuple(expected):
        raise ValueError(
            f"{owner}: key {key!r} has per-sample shape {tuple(got)} (full shape {tuple(x.shape)}, "
            f"batch_size {tuple(td.batch_size)}); expected per-sample shape {tuple(expected)}"
        )
    return x


def missing_state_error(owner: str, key: str, state_keys: Sequence[str]) -> KeyError:
    """The error for a tensordict that lacks a recurrent-state key or ``is_init``."""
    if key == IS_INIT:
        hint = "add torchrl.envs.InitTracker() to the env"
    else:
        hint = "add the module's primer to the env"
    return KeyError(
        f"{owner}: the tensordict has no {key!r} (state keys {list(state_keys)} and 'is_init' are needed). "
        f"To fix it, {hint}: env.append_transform(Compose(InitTracker(), module.make_tensordict_primer())), "
        "or build the env with policy=<the policy> (GymEnv(..., policy=policy)), or use "
        "Collector(..., auto_register_policy_transforms=True)."
    )


def bad_state_shape_error(owner: str, key: str, got, expected) -> ValueError:
    """The error for a state tensor whose per-sample shape does not match the layer."""
    return ValueError(
        f"{owner}: state key {key!r} has per-sample shape {tuple(got)}, expected {tuple(expected)}; "
        "was the primer built for another model (or another state_prefix)?"
    )
