"""TorchRL's ``DQNLoss`` with less plumbing per call: same configuration, keys, value estimator and
results (tested against ``DQNLoss.forward``), fewer TensorDict operations around the same passes.

``DQNLoss.forward`` swaps the online parameters into the network for the online pass and again for
Double DQN's next-action pass, although they already are the network's own parameters (TorchRL's
functional conversion keeps the module's ``Parameter`` objects), and it rebuilds the next state with
``step_mdp`` and two clones. Each swap costs ~45 µs there and back; on a 1-2 ms update that is a
large share of what the loss adds to its arithmetic. ``LeanDQNLoss`` runs the online passes on the
module as it is (checked at construction: the module holds exactly ``value_network_params``), runs
the target pass on a copy of the network bound to the target parameters once (no swap per call),
without autograd, and runs the next-state passes on the copied ``"next"`` entry. Where the value
network is ``TensorDictSequential(net, QValueModule)`` on one-hot actions (the project's Q-network),
the loss runs ``net`` alone and takes the greedy action and its value itself (the Q-value module's
TensorDict work costs more than its arithmetic on a 32-sample minibatch): the same as ``QValueModule``
except at an exact tie, where its one-hot marks every tied action and its value is their sum (twice the
max for two); here the first maximal action and the max (``exploration.greedy_one_hot``).
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.modules import QValueModule
from torchrl.objectives import DQNLoss

# DQNLoss's own action-value selector (private, no public equivalent; tests/test_dqn_loss.py fails if it moves)
from torchrl.objectives.dqn import _select_action_value
from torchrl.objectives.utils import distance_loss

from .exploration import FirstMaxQValueModule, greedy_one_hot


class BoundNetworks:
    """For a TorchRL ``LossModule`` with ``value_network`` and (delayed) target parameters: run the
    online network as the module it is, and the target network as a copy bound to the target
    parameters once, instead of swapping parameters in and out per pass (~45 µs a swap each way)."""

    def _init_bound_networks(self) -> None:
        own = {id(p) for p in self.value_network.parameters()}
        params = list(self.value_network_params.values(True, True))
        # TorchRL's functional conversion keeps the module's Parameter objects: then the online pass
        # needs no swap (checked, not assumed)
        object.__setattr__(self, "_online_is_module", len(params) == len(own) and all(id(p) in own for p in params))
        object.__setattr__(self, "_target_net", None)  # plain attributes: outside the module tree
        object.__setattr__(self, "_target_leaf", None)

    def _target_network(self):
        """A copy of the value network holding the target parameters themselves (bound once, not
        swapped in per call): target updates (``HardUpdate``/``SoftUpdate``, ``load_state_dict``) write
        those tensors in place, so the copy always computes with the current target. Rebound if the
        tensors are replaced (``.to(...)``). Kept out of the module tree: no new state_dict entries."""
        leaf = next(iter(self.target_value_network_params.values(True, True)))
        if self._target_net is None or self._target_leaf is not leaf:
            net = copy.deepcopy(self.value_network)
            self.target_value_network_params.to_module(net)  # no context: the target tensors stay bound
            object.__setattr__(self, "_target_net", net)
            object.__setattr__(self, "_target_leaf", leaf)
        return self._target_net


class LeanDQNLoss(BoundNetworks, DQNLoss):
    """``DQNLoss`` (same arguments) with the online passes run without parameter swaps.

    Falls back to ``DQNLoss.forward`` where its shortcut would not compute the same thing: a value
    network whose parameters are not ``value_network_params`` (e.g. after a user swapped them).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._init_bound_networks()
        vn = self.value_network
        head = vn.module[-1] if isinstance(vn, TensorDictSequential) and len(vn.module) == 2 else None
        # the network before a plain Q-value module (one-hot actions, no mask) runs alone: its greedy
        # action and value are taken here as FirstMaxQValueModule takes them (the first maximal at a tie)
        self._q_head = (type(head) in (QValueModule, FirstMaxQValueModule) and head.action_space == "one_hot"
                        and self.action_space == "one_hot"
                        and head.action_mask_key is None and head.action_value_key == self.tensor_keys.action_value)

    def _q_values(self, network, td: TensorDictBase) -> torch.Tensor:
        """``network``'s action values on ``td`` (written there too); only the network before the Q-value
        module runs where ``_q_head`` (its ("next", state) writes included)."""
        (network.module[0] if self._q_head else network)(td)
        return td.get(self.tensor_keys.action_value)

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        if not self._online_is_module:
            return super().forward(tensordict)
        keys = self.tensor_keys
        td = tensordict.clone(False)
        q = self._q_values(self.value_network, td)  # the online pass, with grad: the module's own parameters
        pred_val_index = _select_action_value(self.action_space, tensordict.get(keys.action), q)
        nxt = td.get("next").clone(False)  # the next state as the online pass left it ("next", state)
        if self.double_dqn:
            with torch.no_grad():  # the online network picks the next action
                q_next = self._q_values(self.value_network, nxt)
                next_action = greedy_one_hot(q_next)[0] if self._q_head else nxt.get(keys.action)
        # no gradient reaches the target network's values (constants of the loss): without autograd the
        # pass is the plain acting step, not a training step that keeps its backward's tensors
        with torch.no_grad():
            next_pred_val = self._q_values(self._target_network(), nxt)
        if self.double_dqn:
            next_value = _select_action_value(self.action_space, next_action, next_pred_val, keepdim=True)
        elif self._q_head:  # the target network's greedy value: its max (one action even at a tie)
            next_value = next_pred_val.max(dim=-1, keepdim=True)[0]
        else:
            next_value = nxt.get(keys.value)
        target_value = self.value_estimator.value_estimate(td, next_value=next_value.detach()).squeeze(-1)
        with torch.no_grad():
            priority = (pred_val_index - target_value).pow(2).unsqueeze(-1)
        tensordict.set(keys.priority, priority, inplace=True)
        loss = distance_loss(pred_val_index, target_value, self.loss_function)
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict))
        return TensorDict(loss=loss)


