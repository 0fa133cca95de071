"""LeanDQNLoss computes what TorchRL's DQNLoss computes: loss, td_error and every gradient."""


import pytest
import torch
from tensordict.nn import TensorDictSequential
from torchrl.modules import QValueModule
from torchrl.objectives import DQNLoss

from osfd_torchrl.algorithms.dqn_loss import LeanDQNLoss
from osfd_torchrl.training.builders import build_env
from osfd_torchrl.training.collectors import make_collector
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.learner import make_learner

CASES = [("ann", "dqn", "single"), ("osfd", "ddqn", "single"), ("osfd", "dqn", "single"),
         ("snn", "ddqn", "single"), ("drqn", "ddqn", "slices"), ("osfd", "ddqn", "slices")]


def _learner_and_sample(model: str, algo: str, replay: str):
    cfg = compose_config("logger.progress=false", "env=u_shape", f"algo={algo}", f"model={model}",
                         "model.hidden_sizes=[32,32]", f"algo.replay.mode={replay}",
                         "algo.replay.slice_len=4", "algo.replay.burn_in=1")
    torch.manual_seed(0)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1))
    collector = make_collector(cfg, learner.policy, 200)
    for data in collector:
        learner._store(data)
    collector.shutdown()
    return learner, cfg


@pytest.mark.parametrize("model, algo, replay", CASES, ids=["-".join(c) for c in CASES])
def test_lean_dqn_loss_equals_torchrls_dqn_loss(model, algo, replay):
    learner, cfg = _learner_and_sample(model, algo, replay)
    qnet = learner.qnet
    kwargs = dict(action_space=learner.explore.spec, delay_value=True, double_dqn=bool(cfg.algo.double),
                  loss_function=cfg.algo.loss)
    lean, torchrl = LeanDQNLoss(qnet, **kwargs), DQNLoss(qnet, **kwargs)
    assert lean._online_is_module and lean._q_head  # the network runs without its Q-value module
    for loss in (lean, torchrl):
        loss.make_value_estimator(gamma=cfg.algo.gamma)
    with torch.no_grad():  # online weights moved since collection (so recomputed next states differ from the
        # stored ones), and a target that differs from the online network, the same in both losses
        for p in qnet.parameters():
            p.add_(0.05 * torch.randn_like(p))
        for t, u in zip(lean.target_value_network_params.values(True, True),
                        torchrl.target_value_network_params.values(True, True)):
            t.copy_(t + 0.01 * torch.randn_like(t))
            u.copy_(t)
    sample = learner._sample()
    params = [p for p in qnet.parameters() if p.requires_grad]
    results = []
    for loss in (lean, torchrl):
        s = sample.clone()
        value = loss(s)["loss"]
        results.append((value.detach(), s.get("td_error"), torch.autograd.grad(value, params)))
    (v1, e1, g1), (v2, e2, g2) = results
    torch.testing.assert_close(v1, v2, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(e1, e2, rtol=1e-6, atol=1e-7)
    for a, b in zip(g1, g2):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("algo", ["dqn", "ddqn"])
def test_a_tie_of_next_action_values_is_worth_the_max_not_the_sum(algo):
    """All target action values equal (read-out weights zero, biases 0.5): the next state is worth 0.5.
    TorchRL's DQN loss through QValueModule sums the tied values (4 x 0.5); through the learner's
    FirstMaxQValueModule it takes the max, as LeanDQNLoss does."""
    learner, cfg = _learner_and_sample("ann", algo, "single")
    kwargs = dict(action_space=learner.explore.spec, delay_value=True, double_dqn=algo == "ddqn")
    plain = TensorDictSequential(learner.qnet[0], QValueModule(spec=learner.explore.spec))
    lean, ours, torchrl = (LeanDQNLoss(learner.qnet, **kwargs), DQNLoss(learner.qnet, **kwargs),
                           DQNLoss(plain, **kwargs))
    for loss in (lean, ours, torchrl):
        loss.make_value_estimator(gamma=0.9)
        with torch.no_grad():
            for name, t in loss.target_value_network_params.items(True, True):
                if "weight" in name:
                    t.zero_()  # every layer: the read-out sees zeros, Q = its bias for every sample
                elif "bias" in name:
                    t.fill_(0.5)
    sample = learner._sample()
    with torch.no_grad():
        q = learner.qnet(sample.clone()).get("action_value")
    pred = (q * sample.get("action")).sum(-1)
    reward, done = sample.get(("next", "reward")).squeeze(-1), sample.get(("next", "done")).squeeze(-1)
    target = reward + 0.9 * 0.5 * (~done).float()
    torch.testing.assert_close(lean(sample.clone())["loss"], ((pred - target) ** 2).mean(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(ours(sample.clone())["loss"], ((pred - target) ** 2).mean(), rtol=1e-5, atol=1e-6)
    if algo == "dqn":  # (Double DQN's next action comes from the online network, untied here)
        assert torchrl(sample.clone())["loss"] != lean(sample.clone())["loss"]


def test_lean_dqn_loss_falls_back_when_the_network_does_not_hold_its_parameters(monkeypatch):
    learner, cfg = _learner_and_sample("ann", "ddqn", "single")
    lean = LeanDQNLoss(learner.qnet, action_space=learner.explore.spec, delay_value=True, double_dqn=True)
    lean.make_value_estimator(gamma=0.9)
    lean._online_is_module = False
    called = []
    monkeypatch.setattr(DQNLoss, "forward", lambda self, td: called.append(1) or {"loss": torch.zeros(())})
    lean(learner._sample())
    assert called == [1]


@pytest.mark.parametrize("model, algo, replay", [("osfd", "ddqn", "single"), ("drqn", "ddqn", "slices"),
                                                 ("osfd", "sarsa", "single")])
def test_the_loss_never_reads_the_stored_next_state(model, algo, replay):
    """The replay leaves ("next", state) out: the online pass writes it from the stored state first."""
    learner, _ = _learner_and_sample(model, algo, replay)
    assert not any(k in learner.replay_keys for k in [("next", s) for s in learner.state_keys])
    sample = learner._sample()
    full = sample.clone()
    for k in learner.state_keys:  # what the stored next state would be: anything, it is overwritten
        full.set(("next", k), torch.randn_like(sample.get(k)))
    torch.testing.assert_close(learner.loss(sample)["loss"], learner.loss(full)["loss"], rtol=0, atol=0)


def test_the_bound_target_network_follows_target_updates_and_loaded_state():
    """The target copy is bound once; HardUpdate's in-place copies and load_state_dict reach it."""
    from torchrl.objectives import HardUpdate

    learner, cfg = _learner_and_sample("osfd", "ddqn", "single")
    kwargs = dict(action_space=learner.explore.spec, delay_value=True, double_dqn=True)
    lean, torchrl = LeanDQNLoss(learner.qnet, **kwargs), DQNLoss(learner.qnet, **kwargs)
    for loss in (lean, torchrl):
        loss.make_value_estimator(gamma=0.9)
    sample = learner._sample()
    lean(sample.clone())  # binds the target copy
    with torch.no_grad():
        for p in learner.qnet.parameters():
            p.add_(0.1 * torch.randn_like(p))
    for loss in (lean, torchrl):
        HardUpdate(loss, value_network_update_interval=1).step()  # target <- the moved online weights
    torch.testing.assert_close(lean(sample.clone())["loss"], torchrl(sample.clone())["loss"], rtol=1e-6, atol=1e-7)
    state = {k: v + 0.05 if "target" in k else v for k, v in lean.state_dict().items()}
    lean.load_state_dict(state)
    torchrl.load_state_dict(state)
    torch.testing.assert_close(lean(sample.clone())["loss"], torchrl(sample.clone())["loss"], rtol=1e-6, atol=1e-7)


def test_epsilon_anneals_per_batch_as_egreedy_does_per_frame():
    """One subtraction per batch follows EGreedyModule.step's per-frame loop (to its float32 drift) and
    stops at eps_end."""
    from torchrl.data import OneHot
    from torchrl.modules import EGreedyModule

    from osfd_torchrl.algorithms.q_learning import anneal_epsilon

    loop, once = (EGreedyModule(OneHot(4), eps_init=1.0, eps_end=0.1, annealing_num_steps=1000) for _ in range(2))
    for frames in [112] * 6 + [50, 300, 112]:
        loop.step(frames)
        anneal_epsilon(once, frames)
        torch.testing.assert_close(once.eps, loop.eps, rtol=0, atol=1e-4)
    assert once.eps.item() == pytest.approx(0.1) and once.eps.dtype == torch.float32
