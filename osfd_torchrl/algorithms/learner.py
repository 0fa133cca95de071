"""What the training loop, checkpoints and ``load_policy`` ask of a learner: one interface that
``QLearner`` (DQN, Double DQN, SARSA) and ``PPOLearner`` both implement, so no caller branches on the
algorithm's name."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


@runtime_checkable
class Learner(Protocol):
    """A TorchRL learner: policies to collect and evaluate with, one update per collected batch."""

    policy: TensorDictModuleBase  # what the collector runs (epsilon-greedy; PPO's sampling actor and its critic)
    updates: int  # gradient steps taken so far

    @property
    def eval_policy(self) -> TensorDictModuleBase:
        """The greedy / deterministic policy (the final evaluation, the curve)."""

    @property
    def stochastic_policy(self) -> TensorDictModuleBase:
        """The policy as it acts while training, without anything it does not need to act (``load_policy``
        with ``deterministic=False``)."""

    @property
    def core_prefixes(self) -> tuple[str, ...]:
        """The metrics prefix of each spiking core of ``policy``, in the order ``find_cores`` gives them."""

    def update(self, data: TensorDictBase, frames: int) -> dict[str, float]:
        """Learn from one collected batch (``frames``: collected so far); returns the scalars to log."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...
