"""Every registered id passes gymnasium's checker, and every factory env passes TorchRL's spec check."""

import gymnasium as gym
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs import GymEnv
from torchrl.envs.utils import check_env_specs

from osfd_torchrl.envs import LAYOUT_NAMES, MAZE_IDS, MAZE_TASKS, PACMAN_IDS, make_env

IDS = list(MAZE_IDS.values()) + list(PACMAN_IDS.values())


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_checker_and_torchrl_specs_pass(env_id):
    env = gym.make(env_id, radius=2)
    check_env(env.unwrapped, skip_render_check=True)
    check_env_specs(GymEnv(env_id, radius=2))


@pytest.mark.parametrize("name", [f"maze:{t}" for t in MAZE_TASKS] + [f"pacman:{n}" for n in LAYOUT_NAMES]
                         + ["CartPole-v1"])
def test_factory_envs_pass_torchrl_spec_checks_with_the_training_transforms(name):
    env = make_env(name, seed=0)
    check_env_specs(env)
    for key in ("is_init", "step_count", "episode_reward"):
        assert key in env.observation_spec.keys()


def test_factory_batches_and_options():
    env = make_env("pacman:mediumClassic", num_envs=8, radius=3, noise=0.2)
    assert env.batch_size == (8,) and env.observation_spec["observation"].shape == (8, 6, 7, 7)
    data = env.rollout(20, break_when_any_done=False)
    assert data["next", "success"].dtype == torch.bool
    maze = make_env("maze:room", num_envs=2, radius=2)
    assert maze.batch_size == (2,) and maze.observation_spec["observation"].shape == (2, 6, 5, 5)
    check_env_specs(maze)


def test_factory_rejects_unknown_names():
    with pytest.raises(ValueError, match="unknown maze task"):
        make_env("maze:w_shape")
    with pytest.raises(ValueError, match="unknown Pac-Man layout"):
        make_env("pacman:bigClassic")
    with pytest.raises(ValueError, match="after the colon"):
        make_env("maze")


def _cartpole_reference(seed: int):
    from torchrl.envs import Compose, InitTracker, RewardSum, StepCounter, TransformedEnv

    env = GymEnv("CartPole-v1")
    env.set_seed(seed)
    return TransformedEnv(env, Compose(InitTracker(), StepCounter(), RewardSum()))


@pytest.mark.parametrize("num_envs", [1, 3])
def test_batched_gym_env_steps_as_gymenv_with_the_three_transforms(num_envs):
    """Same actions, seeds ``seed + i``: every sub-env's observations, rewards, flags and counters equal
    ``GymEnv`` + ``InitTracker``/``StepCounter``/``RewardSum``, across episode ends and partial resets."""
    from torchrl.envs.utils import step_mdp

    from osfd_torchrl.envs.gym_batched import BatchedGymEnv

    ours = make_env("CartPole-v1", num_envs=num_envs, seed=7)
    assert isinstance(ours.base_env, BatchedGymEnv) and ours.batch_size == (num_envs,)
    refs = [_cartpole_reference(7 + i) for i in range(num_envs)]
    gen = torch.Generator().manual_seed(0)
    td, ref_tds = ours.reset(), [r.reset() for r in refs]
    keys = ["observation", "is_init", "step_count", "episode_reward"]
    ends = 0
    for _ in range(300):  # several episodes per sub-env: random actions end CartPole in ~20 steps
        a = torch.randint(0, 2, (num_envs,), generator=gen)
        td["action"] = torch.nn.functional.one_hot(a, 2)
        td = ours.step(td)
        for i, (r, rtd) in enumerate(zip(refs, ref_tds)):
            rtd["action"] = torch.nn.functional.one_hot(a[i], 2)
            rtd = r.step(rtd)
            for k in keys + ["reward", "done", "terminated", "truncated"]:
                assert torch.equal(td["next", k][i], rtd["next", k]), (k, i)
            ref_tds[i] = r.reset() if rtd["next", "done"].item() else step_mdp(rtd)
        ends += int(td["next", "done"].sum())
        td = ours.step_mdp(td) if hasattr(ours, "step_mdp") else step_mdp(td)
        if td["done"].any():
            td = ours.reset(td.set("_reset", td["done"].clone()))
        for i, rtd in enumerate(ref_tds):
            for k in keys:
                assert torch.equal(td[k][i], rtd[k]), ("after reset", k, i)
    assert ends >= 5 * num_envs


def test_batched_gym_env_names_a_bad_action_and_falls_back_for_other_spaces():
    from osfd_torchrl.envs.gym_batched import BatchedGymEnv, supports

    env = make_env("CartPole-v1", num_envs=2, seed=0)
    td = env.reset()
    td["action"] = torch.ones(2, 2, dtype=torch.long)  # two actions at once: not one-hot
    with pytest.raises(ValueError, match=r"one-hot over 2 actions with shape \(2, 2\)"):
        env.step(td)
    assert not supports("Pendulum-v1", {})  # a Box action: GymEnv as before
    assert not isinstance(make_env("Pendulum-v1", seed=0).base_env, BatchedGymEnv)
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        BatchedGymEnv("CartPole-v1", num_envs=0)
