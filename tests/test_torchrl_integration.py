"""The core inside TorchRL's machinery: collectors, replay buffers, DQNLoss, ClipPPOLoss + GAE."""

import functools

import pytest
import torch
from helpers import OBS, cartpole, lively, q_policy
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from torchrl.envs import GymEnv, ParallelEnv
from torchrl.modules import OneHotCategorical, ProbabilisticActor, set_recurrent_mode
from torchrl.objectives import ClipPPOLoss, DQNLoss
from torchrl.objectives.value import GAE

from osfd_torchrl import make_model

pytestmark = pytest.mark.core

STATE = ["lif_v", "lif_psi"]


def _check_carried(data, keys=STATE):
    """state[t+1] == ("next", state)[t] where t is not done; state == 0 wherever is_init."""
    data = data if data.ndim == 2 else data.unsqueeze(0)
    done = data["next", "done"].squeeze(-1)
    init = data["is_init"].squeeze(-1)
    assert init[:, 1:].any(), "need resets inside the batch"
    for k in keys:
        cont = ~done[:, :-1]
        assert torch.equal(data[k][:, 1:][cont], data["next", k][:, :-1][cont]), k
        assert (data[k][init] == 0).all(), k
        assert data["next", k].abs().sum() > 0, f"{k} never moved"


def test_collector_auto_registers_the_primer_and_carries_state():
    policy, _ = q_policy("osfd")
    collector = Collector(cartpole(), policy, frames_per_batch=200, total_frames=200,
                          auto_register_policy_transforms=True)
    data = next(iter(collector))
    collector.shutdown()
    _check_carried(data)


def test_parallel_env_with_partial_resets_carries_state_per_env():
    policy, _ = q_policy("osfd")
    env = ParallelEnv(2, [functools.partial(cartpole, 0), functools.partial(cartpole, 1)])
    collector = Collector(env, policy, frames_per_batch=200, total_frames=200,
                          auto_register_policy_transforms=True)
    data = next(iter(collector))
    collector.shutdown()
    assert data.shape == (2, 100)
    init = data["is_init"].squeeze(-1)
    assert (init[0] != init[1]).any(), "the two envs should reset at different steps"
    _check_carried(data)


def test_multisync_collector_over_two_workers_carries_state():
    policy, _ = q_policy("osfd")
    collector = MultiSyncCollector([functools.partial(cartpole, 0), functools.partial(cartpole, 1)], policy,
                                   frames_per_batch=200, total_frames=200, auto_register_policy_transforms=True)
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    rows = data if data.ndim == 2 else data.reshape(2, -1)
    for row in rows:
        _check_carried(row)


def _collect(policy, frames=300, seed=0):
    collector = Collector(cartpole(seed), policy, frames_per_batch=frames, total_frames=frames,
                          auto_register_policy_transforms=True)
    data = next(iter(collector))
    collector.shutdown()
    return data


def _capture(net, grads=None):
    """Record the action values of every call of ``net`` (the loss calls it several times)."""
    calls = []

    def hook(mod, args, out):
        calls.append(out["action_value"].detach().clone())
        if grads is not None:
            grads.append(out["action_value"].requires_grad)

    net.register_forward_hook(hook)
    return calls


def test_dqn_replay_of_single_transitions_reproduces_collected_q_values():
    policy, net = q_policy("osfd")
    data = _collect(policy)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=64)
    rb.extend(data)
    sample, info = rb.sample(return_info=True)
    idx = info["index"]
    # single transitions: [N, 1] is N sequences of length 1, each from its own stored state
    sample = sample.unsqueeze(-1)
    loss = DQNLoss(policy, action_space=GymEnv("CartPole-v1").action_spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=0.95)
    grads = []
    calls = _capture(net, grads)
    out = loss(sample)
    out["loss"].backward()
    # the online pass is differentiable; the next-state passes (argmax and target) must not be,
    # although they start from the state the online pass recomputed
    assert grads == [True, False, False]
    first = net.synapses[0].weight.grad
    assert torch.isfinite(first).all() and first.abs().sum() > 0
    online, online_next, target_next = calls
    torch.testing.assert_close(online.squeeze(1), data["action_value"][idx])
    nxt = idx + 1
    ok = (~data["next", "done"].squeeze(-1)[idx]) & (nxt < len(data))
    assert ok.sum() > 10
    torch.testing.assert_close(online_next.squeeze(1)[ok], data["action_value"][nxt[ok]])
    torch.testing.assert_close(target_next, online_next)  # target net == online net before any update


@pytest.mark.parametrize("fix", [True, False])
def test_dqn_replay_of_slices_needs_the_next_is_init_fix(fix):
    policy, net = q_policy("osfd")
    data = _collect(policy)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000),
                                sampler=SliceSampler(slice_len=8, traj_key=("collector", "traj_ids")),
                                batch_size=64)
    rb.extend(data)
    sample = rb.sample()
    if fix:  # docs/design.md §2: ("next", "is_init") is never set; slice starts must cut the next pass too
        sample.set(("next", "is_init"), sample["next", "is_init"] | sample["is_init"])
    loss = DQNLoss(policy, action_space=GymEnv("CartPole-v1").action_spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=0.95)
    calls = _capture(net)
    loss(sample)["loss"].backward()
    online, online_next, _ = calls
    # recompute reproduces the collection-time Q values
    with set_recurrent_mode(True):
        recomputed = net(sample.select(*net.in_keys).clone())["action_value"]
    torch.testing.assert_close(recomputed, online)
    rows_online, rows_next = online.reshape(8, 8, 2), online_next.reshape(8, 8, 2)
    same = torch.allclose(rows_next[:, :-1], rows_online[:, 1:])
    assert same == fix


def test_ppo_on_spiking_actor_and_critic_starts_with_unit_importance_weights():
    env_fn = functools.partial(cartpole, 0)
    spec = env_fn().action_spec
    actor_net = lively(make_model("osfd", (OBS,), 2, hidden_sizes=(32, 32), out_key="logits", state_prefix="actor"))
    critic = lively(make_model("osfd", (OBS,), 1, hidden_sizes=(32, 32), out_key="state_value",
                               state_prefix="critic"))
    actor = ProbabilisticActor(actor_net, in_keys=["logits"], out_keys=["action"], spec=spec,
                               distribution_class=OneHotCategorical, return_log_prob=True)
    env = ParallelEnv(2, [env_fn, functools.partial(cartpole, 1)])
    collector = Collector(env, TensorDictSequential(actor, critic), frames_per_batch=128, total_frames=128,
                          auto_register_policy_transforms=True)
    data = next(iter(collector)).exclude("state_value")
    collector.shutdown()
    assert data.shape == (2, 64) and "critic_v" in data.keys()
    gae = GAE(gamma=0.98, lmbda=0.95, value_network=critic, vectorized=True)
    assert not gae.deactivate_vmap
    with torch.no_grad(), set_recurrent_mode(True):
        gae(data)
    assert torch.isfinite(data["advantage"]).all()
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01)
    out = loss(data)
    assert out["clip_fraction"].item() == 0.0
    with set_recurrent_mode(True), torch.no_grad():
        dist = actor.get_dist(data.clone())
    log_w = dist.log_prob(data["action"]) - data["action_log_prob"]
    assert log_w.abs().max() < 1e-5
    # the paper's protocol: single steps replayed from their stored state, [n, 1]
    steps = data.exclude("advantage", "value_target")
    with torch.no_grad():
        gae(steps)  # step mode: the critic reads the stored states
    flat = steps.reshape(-1)[torch.randperm(128)[:32]].unsqueeze(-1)
    out_steps = loss(flat)
    assert out_steps["clip_fraction"].item() == 0.0
    with set_recurrent_mode(True), torch.no_grad():
        lw = actor.get_dist(flat.clone()).log_prob(flat["action"]) - flat["action_log_prob"]
    assert lw.abs().max() < 1e-5
    # the training code's GAE runs the critic as two plain calls (fused kernel); same advantages
    plain = data.exclude("advantage", "value_target")
    with torch.no_grad():
        GAE(gamma=0.98, lmbda=0.95, value_network=critic, vectorized=True, deactivate_vmap=True)(plain)
    torch.testing.assert_close(plain["advantage"], steps["advantage"], rtol=1e-5, atol=1e-5)
    (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).backward()
    assert actor_net.synapses[0].weight.grad.abs().sum() > 0


def test_a_self_resetting_vector_env_still_primes_state_at_episode_starts():
    from osfd_torchrl.envs import make_env

    policy, net = q_policy("osfd")
    env = make_env("CartPole-v1", num_envs=4, seed=0)  # one gymnasium SyncVectorEnv, same-step autoreset
    collector = Collector(env, policy, frames_per_batch=400, total_frames=400, auto_register_policy_transforms=True)
    data = next(iter(collector))
    collector.shutdown()
    assert data.shape == (4, 100)
    _check_carried(data)  # carried within episodes, zero wherever is_init
    flat = data.reshape(-1)
    with set_recurrent_mode(True):  # single-transition replay reproduces the collected Q values
        recomputed = net(flat.select(*net.in_keys).clone().unsqueeze(-1))["action_value"].squeeze(1)
    torch.testing.assert_close(recomputed, flat["action_value"])
