"""The batched maze (N PointMaze boards in one TorchRL env) against N ``MazeEnv``s, step for step.

Equality is exact everywhere (``np.array_equal`` / ``torch.equal``, tolerance 0): the same MuJoCo
arithmetic, the same random calls, the same float32 sums.
"""

import functools
import glob
import os
import tempfile

import numpy as np
import pytest
import torch
from helpers import lively
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import Compose, InitTracker, RewardSum, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import QValueModule

from osfd_torchrl import make_model
from osfd_torchrl.envs import MAZE_TASKS, BatchedMazeEnv, MazeEnv, make_env
from osfd_torchrl.envs.factory import _maze_env
from osfd_torchrl.envs.maze.batched import goal_distance


def _one_hot(a, n=4):
    return torch.nn.functional.one_hot(torch.as_tensor(a), n).long()


def _gym_boards(task, n, seed, **opts):
    """N ``MazeEnv``s driven as ``GymWrapper`` drives one: ``set_seed`` resets with the seed, then
    every episode starts with a plain ``reset()``."""
    envs = [MazeEnv(task, **opts) for _ in range(n)]
    for i, e in enumerate(envs):
        e.reset(seed=seed + i)
    return envs, np.stack([e.reset()[0] for e in envs])


def _drive(task, n, seed, steps, continuous=False, **opts):
    """Run both with the same actions; assert equality at every step. Returns what happened."""
    envs, first = _gym_boards(task, n, seed, discrete=not continuous, **opts)
    env = BatchedMazeEnv(task, num_envs=n, seed=seed, discrete=not continuous, **opts)
    td = env.reset()
    assert np.array_equal(td["observation"].numpy(), first)
    assert td["is_init"].all() and not td["done"].any() and (td["step_count"] == 0).all()
    rng = np.random.default_rng(seed)
    n_act = opts.get("n_actions", 4)
    counts, returns = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.float32)
    ends = {"success": 0, "truncated": 0, "reset_steps": set()}
    for t in range(steps):
        if continuous:
            acts = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
            td["action"] = torch.from_numpy(acts)
        else:
            acts = rng.integers(0, n_act, n)
            td["action"] = _one_hot(acts, n_act)
        full, td = env.step_and_maybe_reset(td)
        nxt = full["next"]
        for i, e in enumerate(envs):
            obs, r, term, trunc, info = e.step(acts[i])
            counts[i] += 1
            returns[i] += np.float32(r)
            assert np.array_equal(nxt["observation"][i].numpy(), obs), (t, i)
            assert nxt["reward"][i].item() == np.float32(r), (t, i)
            assert nxt["terminated"][i].item() == term and nxt["truncated"][i].item() == trunc, (t, i)
            assert nxt["done"][i].item() == (term or trunc) and nxt["success"][i].item() == info["success"][0]
            assert nxt["step_count"][i].item() == counts[i] and nxt["episode_reward"][i].item() == returns[i]
            assert not nxt["is_init"][i].item()
            if term or trunc:  # this board alone starts its next episode, from a clean slate
                ends["success" if term else "truncated"] += 1
                ends["reset_steps"].add(t)
                obs, _ = e.reset()
                counts[i], returns[i] = 0, 0.0
                assert td["is_init"][i].item() and td["step_count"][i].item() == 0
                assert td["episode_reward"][i].item() == 0.0 and not td["done"][i].item()
            else:
                assert not td["is_init"][i].item()
            assert np.array_equal(td["observation"][i].numpy(), obs), (t, i)
    return ends


@pytest.mark.parametrize("task, opts", [
    ("square_random", dict(max_steps=12)),
    ("u_shape", dict(max_steps=20, radius=3, visited=True)),
    ("room", dict(max_steps=15, radius=None, visited=True, n_actions=8)),
])
def test_differential_against_maze_envs_with_partial_resets_and_truncation(task, opts):
    ends = _drive(task, 5, 11, 60, **opts)
    assert ends["truncated"] > 0 and len(ends["reset_steps"]) > 2
    if task != "room":
        assert ends["success"] > 0


@pytest.mark.parametrize("task", list(MAZE_TASKS))
def test_differential_on_every_map_with_the_inert_floor_contact(task):
    """The floor contact dropped (``inert_ground``) changes no bit on any map, at any frame skip."""
    _drive(task, 3, 2, 25, max_steps=9, frame_skip=10 if task == "g1" else 25, step_penalty=-0.01)


def test_differential_continuous_forces():
    ends = _drive("square_random", 4, 3, 40, continuous=True, max_steps=10)
    assert ends["truncated"] > 0


def test_the_mujoco_data_loop_gives_the_same_boards():
    a = BatchedMazeEnv("s_shape", num_envs=3, seed=5, max_steps=20)
    b = BatchedMazeEnv("s_shape", num_envs=3, seed=5, max_steps=20, use_batch=False)
    assert a.boards.engine.use_batch and not b.boards.engine.use_batch
    torch.manual_seed(0)
    da = a.rollout(40, break_when_any_done=False)
    torch.manual_seed(0)
    db = b.rollout(40, break_when_any_done=False)
    assert (da == db).all()


def test_the_same_episodes_as_the_one_env_path_through_torchrl():
    """Every key of a collector-style loop equals that of N one-env makes in a SerialEnv (the old path)."""
    n, opts = 3, dict(max_steps=15, visited=True)
    new = make_env("maze:u_shape", num_envs=n, seed=4, **opts)
    old = TransformedEnv(SerialEnv(n, [functools.partial(_maze_env, "u_shape", 4 + i, opts) for i in range(n)]),
                         Compose(InitTracker(), StepCounter(), RewardSum()))
    acts = torch.randint(0, 4, (50, n), generator=torch.Generator().manual_seed(0))
    runs = []
    for env in (new, old):
        td, rows = env.reset(), []
        for t in range(50):
            td["action"] = _one_hot(acts[t])
            full, td = env.step_and_maybe_reset(td)
            rows.append(full.clone())
        runs.append(torch.stack(rows))
    assert set(runs[0].keys(True, True)) == set(runs[1].keys(True, True))
    for key in runs[0].keys(True, True):
        assert torch.equal(runs[0][key], runs[1][key]), key
    assert runs[0]["next", "done"].sum() >= n


def test_seeds_per_board_are_reproducible():
    a = BatchedMazeEnv("square_random", num_envs=3, seed=7)
    b = BatchedMazeEnv("square_random", num_envs=3, seed=[7, 8, 9])
    alone = BatchedMazeEnv("square_random", num_envs=1, seed=8)
    oa, ob, o1 = a.reset()["observation"], b.reset()["observation"], alone.reset()["observation"]
    assert torch.equal(oa, ob) and torch.equal(oa[1], o1[0])  # board i: seed + i, whatever N
    assert not torch.equal(oa[0], oa[1])
    assert a.set_seed(7) == 10  # the next free seed
    assert torch.equal(a.reset()["observation"], oa)
    c = BatchedMazeEnv("square_random", num_envs=3, seed=[7, None, 9])
    assert torch.equal(c.reset()["observation"][0], oa[0])


def test_specs_pass_bare_in_the_factory_and_with_continuous_actions():
    check_env_specs(BatchedMazeEnv("u_shape", num_envs=4, seed=0, max_steps=10))
    env = make_env("maze:spiral", num_envs=4, seed=0, radius=2)
    assert isinstance(env.base_env, BatchedMazeEnv) and len(env.transform) == 0  # no transform per step
    check_env_specs(env)
    for key in ("is_init", "step_count", "episode_reward", "success"):
        assert key in env.observation_spec.keys()
    cont = make_env("maze:u_shape", num_envs=2, seed=0, discrete=False)
    assert cont.action_spec.shape == (2, 2)
    check_env_specs(cont)
    one = make_env("maze:u_shape", seed=0)  # one env: still MazeEnv through GymWrapper, same specs
    assert one.batch_size == () and one.action_spec.dtype == env.action_spec.dtype


def test_collector_with_the_osfd_policy_zeroes_state_wherever_is_init():
    env = make_env("maze:square_random", num_envs=4, seed=0, max_steps=8)
    net = lively(make_model("osfd", (6, 3, 3), 4, hidden_sizes=(32, 32), state_prefix="lif"))
    policy = TensorDictSequential(net, QValueModule(spec=env.action_spec_unbatched))
    collector = Collector(env, policy, frames_per_batch=4 * 30, total_frames=4 * 30,
                          auto_register_policy_transforms=True)
    data = next(iter(collector))
    collector.shutdown()
    assert data.shape == (4, 30)
    state = [k for k in net.in_keys if k not in ("observation", "is_init")]
    init, done = data["is_init"].squeeze(-1), data["next", "done"].squeeze(-1)
    assert init[:, 1:].any() and (init[:, 0]).all()
    for k in state:
        assert (data[k][init] == 0).all(), k  # a finished board's state never leaks into its next episode
        cont = ~done[:, :-1]
        assert torch.equal(data[k][:, 1:][cont], data["next", k][:, :-1][cont]), k
        assert data["next", k].abs().sum() > 0, f"{k} never moved"
    # the native counters are what StepCounter and RewardSum would have written
    for b in range(4):
        start = 0
        for t in torch.nonzero(done[b]).flatten().tolist():
            assert data["next", "step_count"][b, t].item() == t - start + 1
            total = torch.zeros((), dtype=torch.float32)
            for s in range(start, t + 1):
                total = total + data["next", "reward"][b, s, 0]
            assert data["next", "episode_reward"][b, t, 0].item() == total.item()
            start = t + 1


def test_building_maze_envs_leaves_no_temp_file(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # gymnasium-robotics writes next to gettempdir()
    pattern = os.path.join(tempfile.gettempdir(), "ant_maze*.xml")
    before = len(glob.glob(pattern))
    MazeEnv("u_shape").close()
    make_env("maze:room", seed=0)
    make_env("maze:room", num_envs=3, seed=0)
    BatchedMazeEnv("spiral", num_envs=2)
    assert len(glob.glob(pattern)) == before == 0
    from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

    PointMazeEnv(maze_map=[[1, 1, 1], [1, "r", 1], [1, "g", 1], [1, 1, 1]])  # the leak this guards against
    assert len(glob.glob(pattern)) == 1


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_envs=0), r"num_envs must be a positive integer \(the number of boards\), got 0"),
    (dict(num_envs=-2), "num_envs must be a positive integer"),
    (dict(num_envs=3, seed=[1, 2]), r"expected one int or a list of 3 seeds \(one per board\), got a list of 2"),
    (dict(num_envs=2, seed=-1), "non-negative"),
    (dict(num_envs=2, seed=[1, "a"]), "non-negative integer or None"),
    (dict(num_envs=2, n_actions=5), "n_actions"),
    (dict(num_envs=2, radius=9), "radius"),
])
def test_bad_construction_is_refused_with_what_was_expected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BatchedMazeEnv("u_shape", **kwargs)


def test_bad_factory_input():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        make_env("maze:u_shape", num_envs=0)
    with pytest.raises(ValueError, match="unknown maze task"):
        make_env("maze:w_shape", num_envs=4)
    with pytest.raises(ValueError, match="rendering needs num_envs=1"):
        make_env("maze:u_shape", num_envs=4, render_mode="rgb_array")


def test_bad_action_batches_name_the_expected_shape():
    env = BatchedMazeEnv("u_shape", num_envs=4, seed=0)
    env.reset()
    with pytest.raises(RuntimeError, match=r"expected a tensordict with batch_size \[4\] \(one row per board\), "
                                           r"got \[3\]"):
        env.step(TensorDict({"action": _one_hot([0, 1, 2])}, [3]))
    with pytest.raises(ValueError, match=r"one-hot over 4 compass moves with shape \(4, 4\).*got shape \(4, 3\)"):
        env.step(TensorDict({"action": torch.zeros(4, 3, dtype=torch.long)}, [4]))
    with pytest.raises(ValueError, match=r"not one-hot: row 0 is \[1, 1, 1, 1\] \(4 such rows\)"):
        env.step(TensorDict({"action": torch.ones(4, 4, dtype=torch.long)}, [4]))
    tied = _one_hot([0, 1, 2, 3])
    tied[2, 1] = 1  # a greedy action at an exact tie, as TorchRL's QValueModule writes it
    with pytest.raises(ValueError, match=r"not one-hot: row 2 is \[0, 1, 1, 0\]$"):
        env.step(TensorDict({"action": tied}, [4]))
    cont = BatchedMazeEnv("u_shape", num_envs=2, seed=0, discrete=False)
    cont.reset()
    with pytest.raises(ValueError, match=r"forces in \[-1, 1\] with shape \(2, 2\).*got shape \(2, 3\)"):
        cont.step(TensorDict({"action": torch.zeros(2, 3)}, [2]))
    with pytest.raises(ValueError, match=r"outside \[-1, 1\] or not finite"):
        cont.step(TensorDict({"action": torch.tensor([[0.0, 3.0], [0.0, 0.0]])}, [2]))



def test_the_success_distance_has_pointmazes_bits():
    """PointMaze's test is ``np.linalg.norm(xy - goal) <= 0.45`` per board: the batched distance is the same
    float64, not just close (a last-bit difference could flip a success exactly at the radius)."""
    rng = np.random.default_rng(0)
    xy, goal = rng.uniform(-5, 5, (20000, 2)), rng.uniform(-5, 5, (20000, 2))
    assert np.array_equal(goal_distance(xy, goal), [np.linalg.norm(a - b) for a, b in zip(xy, goal)])
