"""The MiniWorld stand-ins for DeepMind Lab: checkers, seeded resets, rewards on scripted drives, PPO."""

import math
import os
import subprocess
import sys
from collections import deque

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from test_train import FAST, PPO_FAST, cfg_of
from torchrl.envs.utils import check_env_specs

from osfd_torchrl.envs import DMLAB_IDS, make_env
from osfd_torchrl.envs.dmlab import levels
from osfd_torchrl.models import FAMILIES
from osfd_torchrl.train import train

LEFT, RIGHT, FORWARD = 0, 1, 2


def drive_to(env, target, budget=400, tol=0.2):
    """Scripted driver: turn toward ``target`` (x, z) until within 7.5°, then step forward.

    Returns the rewards of every step and the last (terminated, truncated, info).
    """
    rewards, last = [], (False, False, {})
    for _ in range(budget):
        agent = env.unwrapped.agent
        dx, dz = target[0] - agent.pos[0], target[1] - agent.pos[2]
        if math.hypot(dx, dz) < tol:
            break
        err = (math.atan2(-dz, dx) - agent.dir + math.pi) % (2 * math.pi) - math.pi
        action = LEFT if err > math.radians(7.5) else RIGHT if err < -math.radians(7.5) else FORWARD
        _, r, term, trunc, info = env.step(action)
        rewards.append(r)
        last = (term, trunc, info)
        if r or term or trunc:
            break
    return rewards, last


def maze_path(start, goal):
    """Cells from ``start`` to ``goal`` through the fixed maze's openings (BFS)."""
    nbrs = {c: [] for c in levels.MAZE_CELLS}
    for a, b in levels.MAZE_EDGES:
        nbrs[a].append(b)
        nbrs[b].append(a)
    prev, queue = {start: None}, deque([start])
    while queue:
        c = queue.popleft()
        for n in nbrs[c]:
            if n not in prev:
                prev[n] = c
                queue.append(n)
    path, c = [], goal
    while c is not None:
        path.append(c)
        c = prev[c]
    return path[::-1]


def cell_of(pos):
    step = levels.CELL + levels.GAP
    return int(pos[0] // step), int(pos[2] // step)


def drive_path(env, cells):
    rewards, last = [], (False, False, {})
    for cell in cells:
        c = levels.cell_center(cell)
        r, last = drive_to(env, (c[0], c[2]))
        rewards += r
        if any(r) or last[0] or last[1]:
            break
    return rewards, last


@pytest.fixture
def make():
    made = []

    def _make(level, **kw):
        env = gym.make(DMLAB_IDS[level], **kw)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


@pytest.mark.parametrize("level", list(DMLAB_IDS))
def test_every_level_passes_the_gymnasium_checker_and_seeds_fix_the_episode(level, make):
    env = make(level)
    check_env(env.unwrapped, skip_render_check=True)
    a, _ = env.reset(seed=3)
    twin = make(level)
    b, _ = twin.reset(seed=3)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8 and np.array_equal(a, b)
    for act in [FORWARD, LEFT, FORWARD, RIGHT, FORWARD]:
        a, ra, *_ = env.step(act)
        b, rb, *_ = twin.step(act)
        assert np.array_equal(a, b) and ra == rb


def test_static_maze_pays_ten_at_the_fixed_goal_and_ends(make):
    env = make("nav_maze_static")
    env.reset(seed=0)
    assert cell_of(env.unwrapped.agent.pos) == levels.MAZE_START
    rewards, (term, trunc, info) = drive_path(env, maze_path(levels.MAZE_START, levels.MAZE_GOAL))
    assert sum(rewards) == 10.0 and rewards[-1] == 10.0 and term and not trunc and info["success"].item()
    assert len(rewards) < env.unwrapped.max_episode_steps
    env.reset(seed=5)  # the goal and start do not move between episodes
    assert cell_of(env.unwrapped.goal.pos) == levels.MAZE_GOAL and cell_of(env.unwrapped.agent.pos) == levels.MAZE_START


def test_random_goal_maze_respawns_after_the_goal_and_goes_on(make):
    env = make("nav_maze_random_goal")
    goal_cells = set()
    for seed in range(6):
        env.reset(seed=seed)
        goal_cells.add(env.unwrapped.goal_cell)
    assert len(goal_cells) > 1  # the goal is drawn per episode
    env.reset(seed=1)
    u = env.unwrapped
    start = cell_of(u.agent.pos)
    rewards, (term, trunc, info) = drive_path(env, maze_path(start, u.goal_cell))
    assert rewards[-1] == 10.0 and not term and not trunc and info["goals_reached"] == 1
    assert cell_of(u.agent.pos) != u.goal_cell  # respawned elsewhere
    rewards, (term, _, info) = drive_path(env, maze_path(cell_of(u.agent.pos), u.goal_cell))
    assert rewards[-1] == 10.0 and not term and info["goals_reached"] == 2


def test_arena_apples_pay_one_lemons_cost_one_and_the_last_apple_ends_it(make):
    env = make("seekavoid_arena")
    env.reset(seed=0)
    u = env.unwrapped

    def left(sign):
        return sum(1 for _, v in u.pickups if v * sign > 0)

    lemon = next(e for e, v in u.pickups if v < 0)
    rewards, (term, *_rest) = drive_to(env, (lemon.pos[0], lemon.pos[2]))
    assert rewards[-1] == -1.0 and not term and left(-1) == u.n_lemons - 1 and left(+1) == u.n_apples
    total = sum(rewards)
    while left(+1):
        apple = min((e for e, v in u.pickups if v > 0), key=lambda e: np.linalg.norm(e.pos - u.agent.pos))
        rewards, (term, trunc, info) = drive_to(env, (apple.pos[0], apple.pos[2]))
        total += sum(rewards)
        assert not trunc
    lemons_hit = u.n_lemons - left(-1)
    assert term and info["success"].item() and total == u.n_apples - lemons_hit


def test_stairway_offers_a_near_one_and_a_far_twenty(make):
    env = make("stairway_to_melon")
    env.reset(seed=0)
    u = env.unwrapped
    rewards, (term, _, info) = drive_to(env, (u.near_x, 1.0))
    assert rewards[-1] == 1.0 and term and not info["success"].item()
    env.reset(seed=0)
    far, (term, _, info) = drive_to(env, (u.far_x, 1.0))
    assert far[-1] == 20.0 and term and info["success"].item() and len(far) > len(rewards)


def test_torchrl_env_gives_float_images_channels_first_and_stacks_frames():
    env = make_env("dmlab:stairway_to_melon", seed=0, frame_stack=2)
    check_env_specs(env)
    td = env.rollout(5)
    obs = td["observation"]
    assert obs.shape == (5, 6, 64, 64) and obs.dtype == torch.float32 and 0 <= obs.min() and obs.max() <= 1
    assert torch.equal(obs[1, :3], obs[0, 3:])  # the older frame of step 1 is the newer frame of step 0
    with pytest.raises(ValueError, match="valid levels: nav_maze_static"):
        make_env("dmlab:nav_maze")


def test_missing_egl_is_named_with_the_packages_to_install():
    code = ("import ctypes.util; ctypes.util.find_library = lambda name: None\n"
            "from osfd_torchrl.envs.dmlab import import_miniworld\nimport_miniworld()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={k: v for k, v in os.environ.items() if k != "DISPLAY"})
    assert out.returncode != 0
    assert "libEGL" in out.stderr and "libegl1" in out.stderr and "apt-get install" in out.stderr


@pytest.mark.parametrize("family, stack", [(f, 1) for f in FAMILIES] + [("osfd", 2)])
def test_image_ppo_trains_every_family_on_a_level_through_the_entry_point(family, stack, tmp_path):
    cfg = cfg_of("algo=ppo", f"model={family}", "env=dmlab_stairway", f"env.frame_stack={stack}", "total_frames=100",
                 "eval.max_steps=30", *FAST, *PPO_FAST)
    assert cfg.model.backbone == "auto"
    result = train(cfg, tmp_path)
    assert result["episodes"] == 2 and (tmp_path / "eval.json").exists()
    assert "backbone: image" in (tmp_path / "config.yaml").read_text()
