"""SARSA loss for TorchRL (TorchRL has none): target ``r + gamma * Q_target(s', a')``, ``a'`` taken next.

The replayed transition must carry the next action as ``("next", "action")`` (see
``algorithms.q_learning.add_next_action``). Like ``DQNLoss`` it runs the online network on the root
and the target network on ``"next"``, so a stateful network's ``("next", state)`` gives the target
pass its membrane (the paper's table 5), and it runs in recurrent mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs.utils import step_mdp
from torchrl.objectives import LossModule
from torchrl.objectives.utils import distance_loss

from .dqn_loss import BoundNetworks


def select_action_value(values: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Q of the taken action; ``action`` one-hot (``[..., n]``) or an index (``[...]`` / ``[..., 1]``)."""
    if action.shape == values.shape:
        return (values * action.to(values.dtype)).sum(-1)
    idx = action if action.dim() == values.dim() else action.unsqueeze(-1)
    return values.gather(-1, idx.long()).squeeze(-1)


class SARSALoss(BoundNetworks, LossModule):
    """On-policy TD(0) loss: ``(Q(s, a) - [r + gamma * (1 - terminated) * Q_target(s', a')])^2``.

    Args:
        value_network: writes ``action_value`` from the observation (and state keys).
        gamma: discount.
        loss_function: ``"l2"``, ``"l1"`` or ``"smooth_l1"``.
        delay_value: keep target parameters (updated with ``HardUpdate`` / ``SoftUpdate``).
    """

    @dataclass
    class _AcceptedKeys:
        action_value: NestedKey = "action_value"
        action: NestedKey = "action"
        next_action: NestedKey = ("next", "action")
        reward: NestedKey = "reward"
        terminated: NestedKey = "terminated"
        priority: NestedKey = "td_error"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss"]
    value_network: TensorDictModuleBase
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(self, value_network: TensorDictModuleBase, *, gamma: float, loss_function: str = "l2",
                 delay_value: bool = True, reduction: str = "mean") -> None:
        super().__init__()
        self._in_keys = None
        self.reduction = reduction
        self.delay_value = delay_value
        self.convert_to_functional(value_network, "value_network", create_target_params=delay_value)
        self.value_network_in_keys = value_network.in_keys
        self.register_buffer("gamma", torch.tensor(float(gamma)))
        self.loss_function = loss_function
        self._init_bound_networks()

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        keys = [self.tensor_keys.action, self.tensor_keys.next_action, ("next", self.tensor_keys.reward),
                ("next", self.tensor_keys.terminated), *self.value_network_in_keys,
                *[("next", k) for k in self.value_network_in_keys]]
        return list(dict.fromkeys(keys))

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        td = tensordict.clone(False)
        if self._online_is_module:  # the network holds the online parameters: no swap (BoundNetworks)
            self.value_network(td)
        else:
            with self.value_network_params.to_module(self.value_network):
                self.value_network(td)
        pred = select_action_value(td.get(k.action_value), tensordict.get(k.action))
        with torch.no_grad():
            nxt = step_mdp(td, keep_other=False)
            if self.delay_value:
                self._target_network()(nxt)
            else:
                with self.value_network_params.detach().to_module(self.value_network):
                    self.value_network(nxt)
            q_next = select_action_value(nxt.get(k.action_value), tensordict.get(k.next_action))
            reward = tensordict.get(("next", k.reward)).squeeze(-1)
            terminated = tensordict.get(("next", k.terminated)).squeeze(-1)
            target = reward + self.gamma * (~terminated).to(reward.dtype) * q_next
            tensordict.set(k.priority, (pred - target).pow(2).unsqueeze(-1), inplace=True)
        loss = distance_loss(pred, target, self.loss_function)
        return TensorDict(loss=self._reduce_loss(loss, tensordict=tensordict))
