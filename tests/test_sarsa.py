"""SARSALoss: the target uses the action actually taken next, through the target network."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import OneHot
from torchrl.modules import QValueModule

from osfd_torchrl.algorithms import SARSALoss
from osfd_torchrl.algorithms.q_learning import add_next_action

pytestmark = pytest.mark.core


def _qnet():
    lin = torch.nn.Linear(3, 2)
    with torch.no_grad():
        lin.weight.copy_(torch.tensor([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]))
        lin.bias.zero_()
    return TensorDictSequential(TensorDictModule(lin, ["observation"], ["action_value"]),
                                QValueModule(spec=OneHot(2)))


def test_target_is_reward_plus_gamma_q_target_of_the_next_action():
    obs = torch.tensor([[1.0, 1.0, 0.0]])
    nxt = torch.tensor([[3.0, 5.0, 0.0]])  # Q(s') = [3, 10]: greedy would take action 1
    td = TensorDict({
        "observation": obs, "action": torch.tensor([[1, 0]]),
        "next": {"observation": nxt, "action": torch.tensor([[1, 0]]),  # SARSA: a' = 0 was taken
                 "reward": torch.tensor([[0.5]]), "terminated": torch.tensor([[False]]),
                 "done": torch.tensor([[False]])},
    }, [1])
    loss = SARSALoss(_qnet(), gamma=0.9)
    out = loss(td)
    target = 0.5 + 0.9 * 3.0  # Q_target(s', a'=0) = 3, not max = 10
    assert torch.allclose(out["loss"], torch.tensor((1.0 - target) ** 2))
    td["next", "terminated"] = torch.tensor([[True]])
    assert torch.allclose(loss(td)["loss"], torch.tensor((1.0 - 0.5) ** 2))


def test_next_action_is_the_following_step_and_cut_transitions_are_dropped():
    T = 5
    data = TensorDict({
        "action": torch.eye(2)[torch.tensor([0, 1, 1, 0, 1])].long(),
        "next": {"done": torch.tensor([False, True, False, True, False]).unsqueeze(-1),
                 "terminated": torch.tensor([False, True, False, False, False]).unsqueeze(-1)},
    }, [T])
    out = add_next_action(data)
    # kept: t=0 (a'=a_1), t=1 (terminal), t=2 (a'=a_3); dropped: t=3 (truncated), t=4 (end of batch)
    assert out.shape == (3,)
    assert out["next", "action"][0].tolist() == [0, 1] and out["next", "action"][2].tolist() == [1, 0]


def test_the_target_pass_follows_target_updates_made_after_the_first_call():
    """The target network is a copy bound to the target parameters once: in-place updates reach it."""
    from torchrl.objectives import HardUpdate

    obs, nxt = torch.tensor([[1.0, 1.0, 0.0]]), torch.tensor([[3.0, 5.0, 0.0]])
    td = TensorDict({"observation": obs, "action": torch.tensor([[1, 0]]),
                     "next": {"observation": nxt, "action": torch.tensor([[1, 0]]), "reward": torch.tensor([[0.5]]),
                              "terminated": torch.tensor([[False]]), "done": torch.tensor([[False]])}}, [1])
    qnet = _qnet()
    loss = SARSALoss(qnet, gamma=0.9)
    loss(td.clone())  # binds the target copy: Q_target(s', 0) = 3
    with torch.no_grad():
        qnet[0].module.weight[0, 0] = 2.0  # online Q(., 0) doubles: Q(s, 0) = 2, Q(s', 0) = 6
    HardUpdate(loss, value_network_update_interval=1).step()
    target = 0.5 + 0.9 * 6.0
    assert torch.allclose(loss(td.clone())["loss"], torch.tensor((2.0 - target) ** 2))
