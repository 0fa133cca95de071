"""Maze tasks on PointMaze: maps, the egocentric window, physics-driven episodes, errors."""

from collections import deque

import numpy as np
import pytest

from osfd_torchrl.envs import MAZE_TASKS, MazeEnv
from osfd_torchrl.envs.maze.maps import cells, shortest_path, validate_map

PATHS = {"u_shape": 6, "s_shape": 16, "spiral": 34, "room": 12, "g1": 8, "g2": 10}  # docs/design.md §3 maps


@pytest.mark.parametrize("task", list(MAZE_TASKS))
def test_every_map_has_a_path_from_start_to_goal(task):
    m = MAZE_TASKS[task]
    validate_map(m, task)
    if task == "square_random":
        assert not cells(m, "r") and not cells(m, "g") and len(cells(m, 0)) == 25
        return
    (start,), (goal,) = cells(m, "r"), cells(m, "g")
    assert shortest_path(m, start, goal) == PATHS[task]


def test_bad_maps_are_rejected_with_the_place():
    with pytest.raises(ValueError, match="row 1 has 2 cells"):
        validate_map([[1, 1, 1], [1, 1]])
    with pytest.raises(ValueError, match=r"unknown cell 'x' at row 1, column 1"):
        validate_map([[1, 1, 1], [1, "x", 1], [1, 1, 1]])
    with pytest.raises(ValueError, match="unreachable"):
        validate_map([[1, 1, 1, 1, 1], [1, "r", 1, "g", 1], [1, 1, 1, 1, 1]])
    with pytest.raises(ValueError, match="unknown maze task"):
        MazeEnv("w_shape")


def _controller(env):
    """Head for the next cell of the BFS path, braking against the current velocity."""
    i, j = env._cell(env._xy)
    goal = env._goal_cell
    prev, queue = {(i, j): None}, deque([(i, j)])
    while queue:
        c = queue.popleft()
        for n in ((c[0] - 1, c[1]), (c[0] + 1, c[1]), (c[0], c[1] - 1), (c[0], c[1] + 1)):
            if n not in prev and not env.walls[n]:
                prev[n] = c
                queue.append(n)
    c = goal
    while prev[c] not in (None, (i, j)):
        c = prev[c]
    target = np.array(env.maze.cell_rowcol_to_xy(np.array(c)))
    want = target - env._xy - 0.25 * env.sim.point_env.data.qvel
    return int(np.argmax(env._compass @ want))


@pytest.mark.parametrize("task", ["u_shape", "s_shape", "room"])
def test_a_scripted_agent_reaches_the_goal_and_scores_one_minus_step_penalties(task):
    env = MazeEnv(task)
    env.reset(seed=1)
    total, steps, term, trunc = 0.0, 0, False, False
    while not (term or trunc):
        _, r, term, trunc, info = env.step(_controller(env))
        total += r
        steps += 1
    assert term and info["success"][0] and not trunc
    assert total == pytest.approx(1.0 - 1e-4 * (steps - 1))


def test_a_random_agent_is_truncated_with_the_step_penalty():
    env = MazeEnv("spiral", max_steps=20)
    env.reset(seed=0)
    env.action_space.seed(0)
    rewards = []
    for _ in range(20):
        _, r, term, trunc, _ = env.step(env.action_space.sample())
        rewards.append(r)
    assert trunc and not term and rewards == [-1e-4] * 20


def test_one_decision_runs_many_physics_steps_inside_mujoco():
    env = MazeEnv("square_random", frame_skip=25)
    env.reset(seed=0)
    x0 = env._xy.copy()
    env.step(1)  # full force east for 25 x 10 ms
    assert env.sim.point_env.frame_skip == 25
    assert 0.5 < env._xy[0] - x0[0] < 1.0


def test_window_pads_outside_as_wall_and_shows_the_goal_only_inside():
    m = [[1, 1, 1, 1, 1, 1, 1], [1, "r", 0, 0, 0, "g", 1], [1, 1, 1, 1, 1, 1, 1]]
    env = MazeEnv(None, maze_map=m, radius=2)
    obs, _ = env.reset(seed=0)
    wall, goal = obs[0], obs[1]
    assert wall[0].all() and wall[-1].all() and wall[:, :2].all()  # rows/cols outside the 3x7 map
    assert wall[2, 2] == 0 and goal.sum() == 0  # the goal is 4 cells away: not visible at r=2
    env4 = MazeEnv(None, maze_map=m, radius=4)
    obs4, _ = env4.reset(seed=0)
    assert obs4[1].sum() == 1 and obs4[1][4, 8] == 1
    full = MazeEnv(None, maze_map=m, radius=None).reset(seed=0)[0]
    assert full.shape == (7, 3, 7) and full[1, 1, 5] == 1 and full[2, 1, 1] == 1


def test_sub_cell_offset_and_velocity_planes():
    env = MazeEnv("square_random")
    obs, _ = env.reset(seed=0)
    assert np.all(np.abs(obs[2:4]) <= 0.5) and np.all(obs[4:] == 0)
    obs, *_ = env.step(1)
    assert obs[4, 0, 0] > 0.2  # moving east


def test_seeded_resets_are_reproducible():
    a, b = MazeEnv("square_random"), MazeEnv("square_random")
    oa, ob = a.reset(seed=7)[0], b.reset(seed=7)[0]
    assert np.array_equal(oa, ob) and a._goal_cell == b._goal_cell
    for act in (0, 1, 2, 3, 1):
        assert np.array_equal(a.step(act)[0], b.step(act)[0])
    c = MazeEnv("square_random")
    assert c.reset(seed=8)[0].tobytes() != oa.tobytes() or c._goal_cell != a._goal_cell


def test_continuous_actions_for_ppo():
    env = MazeEnv("u_shape", discrete=False)
    env.reset(seed=0)
    assert env.action_space.shape == (2,)
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="outside the action space"):
        env.step(np.array([3.0, 0.0], dtype=np.float32))


@pytest.mark.parametrize("kwargs, match", [(dict(radius=0), "radius"), (dict(radius=5), "radius"),
                                           (dict(n_actions=6), "n_actions"), (dict(frame_skip=0), "frame_skip")])
def test_bad_options_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MazeEnv("u_shape", **kwargs)


def test_an_action_outside_the_space_is_rejected():
    env = MazeEnv("u_shape")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside the action space"):
        env.step(4)


def test_maze_env_leaves_no_model_file_in_the_temp_dir_even_when_unpickled(tmp_path, monkeypatch):
    import glob
    import os
    import pickle
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # gymnasium-robotics writes next to gettempdir()
    pattern = os.path.join(tempfile.gettempdir(), "ant_maze*.xml")
    env = MazeEnv("u_shape", frame_skip=7)
    copy = pickle.loads(pickle.dumps(env))  # PointMazeEnv rebuilds itself (and its file) on unpickling
    assert glob.glob(pattern) == []
    assert copy.sim.point_env.frame_skip == 7
    copy.reset(seed=0)
    env.reset(seed=0)
    assert np.array_equal(copy.step(1)[0], env.step(1)[0])
