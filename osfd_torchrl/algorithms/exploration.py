"""``QValueEGreedyModule``: TorchRL's ``QValueModule`` followed by its ``EGreedyModule``, as one module.

The collection policy of a Q-learner is ``TensorDictSequential(TensorDictSequential(net, QValueModule),
EGreedyModule)``. On one board the two modules and the nested sequence cost more than a small network
itself (~75 µs a decision here, measured: a TensorDict ``get``/``set`` round, a key check and a
dispatch per module). This module is an ``EGreedyModule`` (same arguments, buffers, ``step`` and
state dict, so checkpoints and epsilon schedules carry over) whose forward first takes the greedy
action, then explores with the same random draws in the same order as ``EGreedyModule``: the policy
``TensorDictSequential(net, QValueEGreedyModule(...))`` writes the same ``action``, ``action_value``
and ``chosen_action_value`` as the nested pair, bit for bit (tests/test_exploration.py), except at an
exact tie of action values. There ``QValueModule``'s one-hot action is 1 at every maximal value (and its
chosen value their sum), which is no action: a spiking network's binary features do tie exactly (an
OSFD-DQN run on the spiral maze stopped on one at frame ~27k, the env refusing ``[0, 1, 1, 0]``). Here
the greedy action is the first maximal one, as ``argmax`` and ``QValueModule``'s categorical actions take it.

``FirstMaxQValueModule`` is ``QValueModule`` with that same greedy one-hot action: the greedy (evaluation)
policy ``TensorDictSequential(net, FirstMaxQValueModule(spec))`` needs it as much as collection does (an
ANN DQN run on contestClassic stopped on a tie in a learning-curve evaluation at frame 15,000).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey, expand_as_right
from torchrl.data import OneHot
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import EGreedyModule, QValueModule


class QValueEGreedyModule(EGreedyModule):
    """Greedy one-hot action from ``action_value``, then epsilon-greedy exploration (one-hot actions).

    Args: those of ``EGreedyModule`` (``spec`` must be a ``OneHot`` spec), plus the keys of
    ``QValueModule``: ``action_value_key`` (read, ``[*B, n_actions]``) and ``chosen_action_value_key``
    (written, ``[*B, 1]``). Writes ``action`` (``[*B, n_actions]``, long).
    """

    def __init__(self, spec: OneHot, eps_init: float = 1.0, eps_end: float = 0.1,
                 annealing_num_steps: int = 1000, *, action_key: NestedKey = "action",
                 action_value_key: NestedKey = "action_value",
                 chosen_action_value_key: NestedKey = "chosen_action_value") -> None:
        if not isinstance(spec, OneHot):
            raise TypeError(f"QValueEGreedyModule takes one-hot actions (a OneHot spec), got {type(spec).__name__}; "
                            "use QValueModule + EGreedyModule for other action spaces")
        super().__init__(spec, eps_init=eps_init, eps_end=eps_end, annealing_num_steps=annealing_num_steps,
                         action_key=action_key)
        self.action_value_key, self.chosen_action_value_key = action_value_key, chosen_action_value_key
        self.in_keys = [action_value_key]
        self.out_keys = [action_key, chosen_action_value_key]
        self._action_spec = self.spec[action_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        values = tensordict.get(self.action_value_key, None)
        if values is None:
            raise KeyError(f"{type(self).__name__}: action value key {self.action_value_key!r} not found in "
                           f"{list(tensordict.keys(True))}")
        spec = self._action_spec
        if values.shape[-1:] != spec.shape[-1:]:
            raise ValueError(f"{type(self).__name__}: {self.action_value_key!r} has {values.shape[-1]} action values, "
                             f"the action spec {spec.shape[-1]} actions")
        action, chosen = greedy_one_hot(values)
        if exploration_type() in (ExplorationType.RANDOM, None):
            # EGreedyModule.forward's draws, in its order: the coin per sample, then a random action
            eps = self.eps
            cond = expand_as_right(torch.rand(tensordict.shape, device=eps.device) < eps, action)
            random = spec.rand(action.shape[: action.ndim - spec.ndim])
            action = torch.where(cond, random.to(action.device), action)
        tensordict.set(self.action_key, action)
        tensordict.set(self.chosen_action_value_key, chosen)
        return tensordict


class FirstMaxQValueModule(QValueModule):
    """``QValueModule`` (same arguments) whose one-hot action is the first maximal action value at a tie,
    one action always; its ``chosen_action_value`` is then the max, not the tied values' sum. Reads
    ``action_value`` ``[*B, n_actions]``, writes ``action`` (long, same shape) and ``chosen_action_value``
    ``[*B, 1]``; other action spaces are ``QValueModule``'s."""

    @staticmethod
    def _one_hot(value: torch.Tensor) -> torch.Tensor:
        return greedy_one_hot(value)[0]


def greedy_one_hot(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The greedy one-hot action of ``values`` ``[*B, n]`` (long) and its value ``[*B, 1]``: the first
    maximal action at a tie, one action always (``QValueModule`` marks every tied one)."""
    idx = values.argmax(dim=-1, keepdim=True)
    return torch.zeros_like(values, dtype=torch.long).scatter_(-1, idx, 1), values.gather(-1, idx)


class EpsilonActions(TensorDictModuleBase):
    """``policy``'s action, replaced by a uniform random one (``spec.rand()``) with probability ``epsilon``
    per env and step: DQN's evaluation protocol (Mnih et al. 2015 act with epsilon = 0.05) for any policy,
    a Q-network's greedy action or an actor's mode alike. Draws from torch's global generator (seed it)."""

    def __init__(self, policy: TensorDictModuleBase, spec, epsilon: float, action_key: NestedKey = "action") -> None:
        super().__init__()
        if not 0.0 <= float(epsilon) <= 1.0:
            raise ValueError(f"epsilon must lie in [0, 1], got {epsilon}")
        self.policy, self.spec, self.epsilon, self.action_key = policy, spec, float(epsilon), action_key
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.policy(tensordict)
        action = tensordict.get(self.action_key)
        batch = tensordict.batch_size
        flip = torch.rand(batch, device=action.device) < self.epsilon
        if flip.any():
            tensordict.set(self.action_key, torch.where(expand_as_right(flip, action), self._random(action), action))
        return tensordict

    def _random(self, action: torch.Tensor) -> torch.Tensor:
        """A uniform random action of ``action``'s shape. A batched env's spec covers its own batch
        (Pac-Man with one board: ``[1, 5]``, as its action), so it is expanded, not drawn per batch
        again (``spec.rand(batch)`` gave ``[1, 1, 5]``: the env could not step); as ``EGreedyModule``."""
        spec = self.spec
        if spec.shape != action.shape:
            n = len(spec.shape)
            if n and tuple(action.shape[-n:]) != tuple(spec.shape):
                raise ValueError(f"the action's shape {tuple(action.shape)} does not end in the action "
                                 f"spec's shape {tuple(spec.shape)}")
            spec = spec.expand(action.shape)
        return spec.rand().to(action.device)
