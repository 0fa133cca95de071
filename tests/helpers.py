"""Small builders shared by the tests: a spiking Q-network that actually spikes, CartPole envs."""

from __future__ import annotations

import os
import shutil

import pytest
import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs import GymEnv, StepCounter, TransformedEnv
from torchrl.modules import QValueModule

from osfd_torchrl import make_model
from osfd_torchrl.spiking import backend as _backend

OBS = 4  # CartPole


def lively(model, gain: float = 6.0):
    """Scale the synapse weights so random weights make spikes (and membranes) non-trivial."""
    with torch.no_grad():
        for name, p in model.named_parameters():
            if "synapses" in name and name.endswith("weight"):
                p.mul_(gain)
    return model


def cartpole(seed: int = 0):
    env = TransformedEnv(GymEnv("CartPole-v1"), StepCounter())
    env.set_seed(seed)
    return env


def q_policy(family: str = "osfd", prefix: str = "lif", **options):
    env = GymEnv("CartPole-v1")
    net = lively(make_model(family, (OBS,), 2, hidden_sizes=(32, 32), state_prefix=prefix, **options))
    return TensorDictSequential(net, QValueModule(spec=env.action_spec)), net


def kernel_skip_reason() -> str | None:
    """Why the fused-kernel tests cannot run here, or None. Only a kernel switched off (OSFD_FUSED=0) or a
    machine without a C++ compiler or ninja skips them: where both exist, a kernel that fails to build
    fails its tests."""
    reason = _backend.unavailable_reason()
    if reason is None:
        return None
    _backend._ensure_ninja_on_path()
    if not _backend._FUSED or shutil.which(os.environ.get("CXX", "c++")) is None or shutil.which("ninja") is None:
        return f"fused kernel unavailable: {reason}"
    return None


requires_kernel = pytest.mark.skipif(kernel_skip_reason() is not None, reason=str(kernel_skip_reason()))


class KernelSpy:
    """Stands in for the loaded kernel (``monkeypatch.setattr(backend, "_EXT", ...)``) and records which
    entry points run."""

    def __init__(self, ext, calls: list[str]):
        self._ext, self._calls = ext, calls

    def __getattr__(self, name):
        self._calls.append(name)
        return getattr(self._ext, name)
