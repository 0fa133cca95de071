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
