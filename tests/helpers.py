"""Small builders shared by the tests: a spiking Q-network that actually spikes, CartPole envs."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs import GymEnv, StepCounter, TransformedEnv
from torchrl.modules import QValueModule

from osfd_torchrl import make_model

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
