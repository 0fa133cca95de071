"""QValueEGreedyModule acts exactly as TorchRL's QValueModule followed by EGreedyModule."""


import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Categorical, OneHot
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule, QValueModule

from osfd_torchrl.algorithms.exploration import FirstMaxQValueModule, QValueEGreedyModule
from osfd_torchrl.training.config import compose_config


def _policies(n_actions=4, eps=0.5):
    torch.manual_seed(0)
    net = TensorDictModule(torch.nn.Linear(6, n_actions), ["observation"], ["action_value"])
    spec = OneHot(n_actions)
    nested = TensorDictSequential(TensorDictSequential(net, QValueModule(spec=spec)),
                                  EGreedyModule(spec, eps_init=eps, eps_end=min(eps, 0.1), annealing_num_steps=100))
    fused = TensorDictSequential(net, QValueEGreedyModule(spec, eps_init=eps, eps_end=min(eps, 0.1),
                                                          annealing_num_steps=100))
    return nested, fused


@pytest.mark.parametrize("batch", [[], [1], [16], [3, 5]], ids=["unbatched", "b1", "b16", "b3x5"])
@pytest.mark.parametrize("mode", [ExplorationType.RANDOM, ExplorationType.DETERMINISTIC], ids=["random", "greedy"])
def test_fused_exploration_writes_what_qvalue_and_egreedy_write(batch, mode):
    nested, fused = _policies()
    td = TensorDict({"observation": torch.randn(*batch, 6)}, batch)
    outs = []
    for policy in (nested, fused):
        torch.manual_seed(7)
        with set_exploration_type(mode), torch.no_grad():
            outs.append([policy(td.clone()) for _ in range(20)])
    for a, b in zip(*outs):
        assert set(a.keys()) == set(b.keys())
        for key in ("action", "action_value", "chosen_action_value"):
            assert a[key].dtype == b[key].dtype and torch.equal(a[key], b[key]), key
    explored = any(not torch.equal(o["action"], (o["action_value"] == o["action_value"].max(-1, True)[0]).long())
                   for o in outs[1])
    assert explored == (mode == ExplorationType.RANDOM)  # eps 0.5: some of the 20 calls explored


def test_tied_action_values_give_one_action_the_first_maximal_one():
    # QValueModule marks every tied action (all four here) and sums their values: no action an env takes
    # (a spiking network's binary features do tie exactly; an OSFD run stopped on [0, 1, 1, 0])
    nested, fused = _policies(eps=0.0)  # no exploration: the greedy action itself
    linear = fused[0].module  # the network both policies share
    linear.weight.data.zero_()
    linear.bias.data.copy_(torch.tensor([0.3, 0.7, 0.7, 0.1])[: linear.bias.numel()])
    td = TensorDict({"observation": torch.randn(5, 6)}, [5])
    a, b = nested(td.clone()), fused(td.clone())
    assert (a["action"].sum(-1) > 1).all()  # TorchRL's module: more than one action per row
    assert torch.equal(b["action"], torch.tensor([[0, 1, 0, 0][: linear.bias.numel()]] * 5))
    torch.testing.assert_close(b["chosen_action_value"], torch.full((5, 1), 0.7))
    untied = TensorDict({"observation": torch.randn(5, 6)}, [5])
    linear.weight.data.normal_()
    assert torch.equal(nested(untied.clone())["action"], fused(untied.clone())["action"])  # otherwise the same


def test_greedy_qvalue_module_takes_the_first_maximal_action_at_a_tie():
    spec = OneHot(4)
    values = torch.tensor([[0.3, 0.7, 0.7, 0.1], [0.2, 0.2, 0.2, 0.2], [0.9, 0.1, 0.5, 0.0]])
    td = FirstMaxQValueModule(spec=spec)(TensorDict({"action_value": values}, [3]))
    assert torch.equal(td["action"], torch.tensor([[0, 1, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]))
    torch.testing.assert_close(td["chosen_action_value"], torch.tensor([[0.7], [0.2], [0.9]]))
    untied = TensorDict({"action_value": torch.randn(7, 4)}, [7])
    theirs = QValueModule(spec=spec)(untied.clone())
    for key in ("action", "chosen_action_value"):
        assert torch.equal(FirstMaxQValueModule(spec=spec)(untied.clone())[key], theirs[key])


def test_evaluation_of_a_q_learner_with_tied_action_values_takes_one_action_each_step():
    # how it failed: an ANN DQN's greedy evaluation on contestClassic sent a two-hot action to the env

    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.evaluate import evaluate
    from osfd_torchrl.training.learner import make_learner

    cfg = compose_config("logger.progress=false", "env=contestClassic", "model=ann", "model.hidden_sizes=[16]")
    torch.manual_seed(0)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1))
    for p in learner.qnet.parameters():
        p.data.zero_()  # every action value 0: a tie of all five at every step
    result = evaluate(build_env(cfg.env, 1, 1), learner.eval_policy, 2, 30)
    assert result["episodes"] == 2 and result["top_action_share"] == 1.0  # the first action, every step


def test_an_env_names_the_action_row_that_is_not_one_hot():
    from osfd_torchrl.envs.pacman.torchrl_env import PacmanTorchEnv

    env = PacmanTorchEnv("mediumClassic")
    td = env.reset()
    td["action"] = torch.tensor([[0, 1, 1, 0, 0]])
    with pytest.raises(ValueError, match=r"not one-hot: row 0 is \[0, 1, 1, 0, 0\]"):
        env.step(td)


def test_epsilon_schedule_and_state_dict_are_egreedys():
    spec = OneHot(3)
    plain = EGreedyModule(spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=10)
    fused = QValueEGreedyModule(spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=10)
    assert fused.state_dict().keys() == plain.state_dict().keys()
    plain.step(4)
    fused.load_state_dict(plain.state_dict())  # a checkpoint of the nested policy loads
    assert fused.eps.item() == pytest.approx(0.64)


def test_bad_specs_and_inputs_are_refused_with_what_was_expected():
    with pytest.raises(TypeError, match="OneHot"):
        QValueEGreedyModule(Categorical(4))
    module = QValueEGreedyModule(OneHot(4))
    with pytest.raises(ValueError, match="3 action values, the action spec 4"):
        module(TensorDict({"action_value": torch.zeros(2, 3)}, [2]))
    with pytest.raises(KeyError, match="action_value"):
        module(TensorDict({"q": torch.zeros(2, 4)}, [2]))


@pytest.mark.parametrize("name,num_envs", [("pacman:smallGrid", 1), ("pacman:smallGrid", 3),
                                           ("maze:u_shape", 1), ("maze:u_shape", 4)])
def test_epsilon_actions_draw_actions_the_env_steps_on_whatever_its_batch(name, num_envs):
    from osfd_torchrl.algorithms.exploration import EpsilonActions
    from osfd_torchrl.envs import make_env

    env = make_env(name, num_envs=num_envs, seed=0)
    spec = env.action_spec
    first = torch.zeros(spec.shape, dtype=spec.dtype)
    first[..., 0] = 1
    greedy = TensorDictModule(lambda obs: first.clone(), in_keys=["observation"], out_keys=["action"])
    torch.manual_seed(0)
    data = env.rollout(6, EpsilonActions(greedy, spec, 1.0), break_when_any_done=False)
    actions = data["action"].long()
    assert actions.shape == (*data.batch_size, *spec.shape[len(env.batch_size):])  # one action per board and step
    assert (actions.sum(-1) == 1).all()  # one-hot: a move the env took
    assert (actions.argmax(-1) != 0).any()  # epsilon 1: drawn at random, not the greedy first move


def test_epsilon_actions_refuse_an_action_that_does_not_match_the_spec():
    from osfd_torchrl.algorithms.exploration import EpsilonActions

    wrong = TensorDictModule(lambda obs: torch.zeros(2, 3), in_keys=["observation"], out_keys=["action"])
    with pytest.raises(ValueError, match=r"action's shape \(2, 3\) does not end in the action spec's shape \(4,\)"):
        EpsilonActions(wrong, OneHot(4), 1.0)(TensorDict({"observation": torch.zeros(2, 1)}, [2]))
