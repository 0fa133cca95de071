"""The training entry point: every algo x family trains, runs are reproducible, sweeps, errors (resume and
kills: tests/test_resume.py, tests/test_faults.py)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from osfd_torchrl.algorithms import ConfigError
from osfd_torchrl.models import FAMILIES
from osfd_torchrl.train import train
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.metrics import read_metrics

ROOT = Path(__file__).parents[1]
FAST = ["model.hidden_sizes=[32,32]", "eval.episodes=2", "logger.progress=false", "logger.log_interval=100",
        "checkpoint.interval=0", "collector.frames_per_batch=50"]
Q_FAST = ["algo.init_random_frames=50", "algo.batch_size=16"]
PPO_FAST = ["algo.num_envs=2", "algo.rollout_len=25", "algo.epochs=2", "algo.minibatch_rows=1"]


def cfg_of(*overrides):
    return compose_config(*overrides)


def rows(run_dir):
    with open(Path(run_dir) / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("algo", ["dqn", "ddqn", "sarsa", "ppo"])
def test_every_algo_and_family_trains_a_few_hundred_frames(algo, family, tmp_path):
    extra = PPO_FAST if algo == "ppo" else Q_FAST
    cfg = cfg_of(f"algo={algo}", f"model={family}", "env=cartpole", "total_frames=200", *FAST, *extra)
    result = train(cfg, tmp_path)
    assert result["episodes"] == 2 and len(result["returns"]) == 2
    table = rows(tmp_path)
    assert int(table[-1]["frames"]) >= 200 and float(table[-1]["updates"]) > 0
    assert (tmp_path / "learning_curve.png").stat().st_size > 0 and (tmp_path / "checkpoint.pt").exists()
    if family in ("osfd", "osfd_fixed", "qann", "snn"):
        rate = "actor_rate_l0" if algo == "ppo" else "rate_l0"
        assert table[-1][rate] != ""
    if family == "osfd":
        assert 0.1 <= float(table[-1]["actor_tau_l0" if algo == "ppo" else "tau_l0"]) <= 0.9


def test_maze_dqn_writes_success_and_the_eval_file(tmp_path):
    cfg = cfg_of("algo=dqn", "model=osfd", "env=u_shape", "total_frames=300", *FAST, *Q_FAST)
    train(cfg, tmp_path)
    ev = json.loads((tmp_path / "eval.json").read_text())
    assert {"mean", "std", "returns", "success_rate"} <= set(ev) and ev["env"] == "maze-u_shape"
    energy = ev["energy"]
    assert energy["acs_per_decision"] > 0 and energy["macs_per_decision"] > 0
    assert 0 <= energy["neurons"]["core0.lif0"]["mortality"] <= 1 and (tmp_path / "membranes.pt").exists()
    assert energy["energy_uj_per_episode"] > energy["energy_uj_per_decision"]
    assert (tmp_path / "membranes_training.pt").exists() and rows(tmp_path)[-1]["entropy"] != ""
    assert rows(tmp_path)[-1]["success_rate"] != ""


def test_eval_interval_writes_the_greedy_curve_from_frame_zero_without_changing_training(tmp_path):
    args = ("algo=dqn", "model=osfd", "env=u_shape", "total_frames=300", *FAST, *Q_FAST)
    train(cfg_of(*args, "eval.interval=100", "eval.curve_episodes=1", "eval.max_steps=30"), tmp_path / "a")
    train(cfg_of(*args), tmp_path / "b")
    curve = read_metrics(tmp_path / "a" / "eval_curve.csv")
    frames = [int(r["frames"]) for r in curve]
    assert frames[0] == 0 and frames == sorted(set(frames)) and frames[-1] == int(rows(tmp_path / "a")[-1]["frames"])
    assert all(r["success_rate"] != "" and float(r["episodes"]) == 1 for r in curve)
    assert [float(r["wall_time"]) for r in curve] == sorted(float(r["wall_time"]) for r in curve)
    drop = ("wall_time",)
    same = [[(k, v) for k, v in r.items() if k not in drop] for r in rows(tmp_path / "a")]
    assert same == [[(k, v) for k, v in r.items() if k not in drop] for r in rows(tmp_path / "b")]
    assert not (tmp_path / "b" / "eval_curve.csv").exists()  # eval.interval=0, the default: no curve


def test_pacman_ppo_and_continuous_maze_ppo(tmp_path):
    train(cfg_of("algo=ppo", "model=osfd", "env=smallGrid", "total_frames=100", *FAST, *PPO_FAST), tmp_path / "a")
    train(cfg_of("algo=ppo", "model=ann", "env=u_shape", "algo.continuous=true", "total_frames=100", *FAST,
                 *PPO_FAST), tmp_path / "b")
    assert (tmp_path / "a" / "eval.json").exists() and (tmp_path / "b" / "eval.json").exists()


def test_same_seed_gives_the_same_first_metrics_rows(tmp_path):
    cfg = cfg_of("algo=dqn", "model=osfd", "env=cartpole", "total_frames=300", *FAST, *Q_FAST)
    train(cfg, tmp_path / "a")
    train(cfg, tmp_path / "b")
    a, b = rows(tmp_path / "a"), rows(tmp_path / "b")
    for ra, rb in zip(a, b):
        ra.pop("wall_time"), rb.pop("wall_time")
        assert ra == rb


def test_slices_replay_with_burn_in_and_half_precision_state(tmp_path):
    cfg = cfg_of("algo=ddqn", "model=osfd", "env=cartpole", "total_frames=200", *FAST, "algo.replay.mode=slices",
                 "algo.replay.half_state=true", *Q_FAST)
    train(cfg, tmp_path)
    assert float(rows(tmp_path)[-1]["updates"]) > 0


def test_incompatible_combinations_say_why(tmp_path):
    with pytest.raises(ConfigError, match="needs a discrete action space"):
        train(cfg_of("algo=dqn", "env=gym", "env.id=Pendulum-v1", *FAST), tmp_path / "a")
    with pytest.raises(ConfigError, match="model=drqn needs algo.replay.mode=slices"):
        train(cfg_of("algo=dqn", "model=drqn", "algo.replay.mode=single", "env=cartpole", *FAST), tmp_path / "b")
    with pytest.raises(ConfigError, match="resume: no checkpoint.pt"):
        train(cfg_of("env=cartpole", "resume=true", *FAST), tmp_path / "empty")


def _cli(*args, timeout=300, check=True):
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.train", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(proc.stderr[-3000:])
    return proc


def test_unknown_choice_prints_hydras_list_and_bad_combination_one_line(tmp_path):
    proc = _cli("algo=a2c", check=False)
    assert proc.returncode != 0 and "Available options" in proc.stderr and "ppo" in proc.stderr
    proc = _cli("model=lstm", check=False)
    assert "Available options" in proc.stderr and "osfd_fixed" in proc.stderr
    proc = _cli("env=bigMaze", check=False)
    assert "Available options" in proc.stderr and "mediumClassic" in proc.stderr
    proc = _cli("algo=sarsa", "env=gym", "env.id=Pendulum-v1", f"hydra.run.dir={tmp_path / 'bad'}", check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("error: algo=sarsa needs a discrete action space")


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_two_seed_multirun_produces_two_run_dirs_with_evaluations(launcher, tmp_path):
    sweep = tmp_path / "sweep"
    _cli("-m", "seed=0,1", f"hydra/launcher={launcher}", "env=cartpole", "total_frames=100", *FAST,
         *Q_FAST, f"hydra.sweep.dir={sweep}", timeout=600)
    evals = sorted(sweep.rglob("eval.json"))
    assert len(evals) == 2
    assert {json.loads(p.read_text())["seed"] for p in evals} == {0, 1}


def test_multi_process_collection_with_two_workers(tmp_path):
    cfg = cfg_of("algo=dqn", "model=osfd", "env=cartpole", "total_frames=200", "collector.workers=2", *FAST, *Q_FAST)
    train(cfg, tmp_path)
    assert int(rows(tmp_path)[-1]["frames"]) >= 200


def test_vectorized_collection_for_q_learning(tmp_path):
    cfg = cfg_of("algo=sarsa", "model=osfd", "env=cartpole", "total_frames=200", "collector.num_envs=4", *FAST, *Q_FAST)
    train(cfg, tmp_path)
    assert int(rows(tmp_path)[-1]["frames"]) >= 200 and float(rows(tmp_path)[-1]["updates"]) > 0


def test_a_batch_is_a_whole_number_of_steps_of_all_envs():
    """frames_per_batch=100 on 16 maze boards: 7 steps of every board (112 frames), no collector warning."""
    import warnings

    from osfd_torchrl.training.collectors import make_collector

    cfg = cfg_of("algo=dqn", "model=ann", "env=u_shape", "collector.num_envs=16", "collector.frames_per_batch=100")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        collector = make_collector(cfg, None, 224)
        data = next(iter(collector))
    collector.shutdown()
    assert data.shape == (16, 7)


@pytest.mark.parametrize("env, extra", [("env=smallGrid", []), ("env=cartpole", ["collector.num_envs=2"])])
def test_drqn_slices_train_on_batched_envs(env, extra, tmp_path):
    """Slices of a batched env ([B, T] batches: Pac-Man's native batch, or several envs) replay fine."""
    cfg = cfg_of("algo=dqn", "model=drqn", env, "total_frames=300", *FAST, *Q_FAST, *extra)
    result = train(cfg, tmp_path)
    assert result["episodes"] == 2 and float(rows(tmp_path)[-1]["updates"]) > 0


@pytest.mark.parametrize("family, algo, mode", [("ann", "dqn", "single"), ("osfd", "dqn", "single"),
                                                 ("osfd", "sarsa", "single"), ("drqn", "dqn", "slices")])
def test_replay_stores_what_the_loss_reads_and_nothing_else(family, algo, mode):
    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of(f"algo={algo}", f"model={family}", "env=cartpole", *FAST, *Q_FAST)
    learner = make_learner(cfg, build_env(cfg.env, 0))
    assert learner.mode == mode
    collector = make_collector(cfg, learner.policy, 100)
    for data in collector:
        learner.update(data, 0)  # frame 0: store only, no gradient step
    collector.shutdown()
    stored = set(learner.buffer[:].keys(True, True)) - {"index"}
    recomputed = {("next", k) for k in learner.state_keys}  # the online pass writes them before the target reads
    wanted = (set(learner.loss.in_keys) - recomputed) | ({("collector", "traj_ids")} if mode == "slices" else set())
    assert stored == wanted and not stored & recomputed
    sample = learner._sample()
    assert sample.batch_dims == (1 if family == "ann" else 2)
    loss = learner.loss(sample)["loss"]
    loss.backward()  # the loss finds everything it reads


@pytest.mark.parametrize("family, mode", [("ann", "single"), ("osfd", "single"), ("drqn", "slices")])
def test_a_round_of_updates_draws_its_minibatches_in_one_buffer_call(family, mode):
    """100 frames at one update per 4 frames: 25 gradient steps, their minibatches drawn together
    (uniform with replacement from a buffer the steps do not change), each of the configured size."""

    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of("algo=dqn", f"model={family}", "env=cartpole", *FAST, *Q_FAST, "collector.frames_per_batch=100")
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 200)
    batches = list(collector)
    collector.shutdown()
    learner.update(batches[0], 0)  # store only
    draws, steps, seen = [], [], []
    sample = learner.buffer.sample
    learner.buffer.sample = lambda n: draws.append(n) or sample(n)
    step = learner.optim.step
    learner.optim.step = lambda *a, **k: steps.append(1) or step(*a, **k)
    loss = learner.loss.forward
    learner.loss.forward = lambda td: seen.append(td.shape) or loss(td)
    learner.update(batches[1], 200)
    assert learner.updates == 25 and len(steps) == 25 and draws == [25 * learner.minibatch_rows]
    per_step = {"single": torch.Size([16] if family == "ann" else [16, 1]),
                "slices": torch.Size([learner.minibatch_rows // 8, 8])}[mode]
    assert seen == [per_step] * 25


def test_fused_adam_makes_the_same_steps_as_plain_adam():

    from osfd_torchrl.algorithms.optim import make_adam

    torch.manual_seed(0)
    a, b = torch.nn.Linear(5, 3), torch.nn.Linear(5, 3)
    b.load_state_dict(a.state_dict())
    fused, plain = make_adam(a.parameters(), lr=1e-2), torch.optim.Adam(b.parameters(), lr=1e-2)
    assert fused.defaults["fused"]
    for _ in range(5):
        x = torch.randn(8, 5)
        for net, opt in ((a, fused), (b, plain)):
            opt.zero_grad()
            net(x).pow(2).sum().backward()
            opt.step()
    for p, q in zip(a.parameters(), b.parameters()):
        torch.testing.assert_close(p, q, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("scale", [0.5, 1.0, 1.0 + 1e-7, 2.0, float("nan")])
def test_gradient_clipping_matches_torch_on_both_sides_of_the_threshold(scale, monkeypatch):
    """The learners' clipping skips only a scaling by exactly 1: gradients and norm bit for bit what
    ``clip_grad_norm_`` gives, below, at (within its 1e-6), above the limit and on a NaN gradient."""
    from osfd_torchrl.algorithms.optim import clip_grad_norm

    torch.manual_seed(0)
    mine = [torch.nn.Parameter(torch.randn(s)) for s in ((4, 3), (3,), (2, 2, 2))]
    for p in mine:
        p.grad = torch.randn_like(p)
    total = torch.nn.utils.get_total_norm([p.grad for p in mine]).item()
    max_norm = total * (2.0 if scale != scale else scale)  # NaN: a finite limit, a NaN gradient
    if scale != scale:
        mine[1].grad[0] = float("nan")
    ref = [torch.nn.Parameter(p.detach().clone()) for p in mine]
    for p, q in zip(mine, ref):
        q.grad = p.grad.clone()
    scaled = []
    monkeypatch.setattr(torch.nn.utils, "clip_grads_with_norm_",
                        lambda *a, _f=torch.nn.utils.clip_grads_with_norm_, **k: scaled.append(1) or _f(*a, **k))
    got = clip_grad_norm(mine, max_norm)
    assert scaled == ([] if scale == 2.0 else [1])  # skipped only where torch's factor is exactly 1
    want = torch.nn.utils.clip_grad_norm_(ref, max_norm, foreach=True)
    torch.testing.assert_close(got, want, rtol=0, atol=0, equal_nan=True)
    for p, q in zip(mine, ref):
        torch.testing.assert_close(p.grad, q.grad, rtol=0, atol=0, equal_nan=True)
    assert clip_grad_norm([torch.nn.Parameter(torch.zeros(2))], 1.0).item() == 0.0  # no gradient yet


def test_reward_scale_scales_what_the_loss_learns_and_leaves_the_score(tmp_path):
    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of("algo=dqn", "model=ann", "env=smallGrid", "algo.reward_scale=0.01", *FAST, *Q_FAST)
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 100)
    data = next(iter(collector))
    collector.shutdown()
    score = data["next", "reward"].clone()
    learner.update(data, 0)  # frame 0: store only
    assert torch.equal(data["next", "reward"], score) and score.abs().max() >= 1  # the batch keeps the game's score
    assert torch.allclose(learner.buffer[:]["next", "reward"], score.reshape(-1, 1) * 0.01)


@pytest.mark.parametrize("family, scheme", [("osfd", "transitions"), ("ann", "transitions"), ("drqn", "rows")])
def test_ppo_minibatches_are_a_permutation_of_the_batch_and_lose_nothing_the_loss_reads(family, scheme):
    """Each epoch's minibatches are the permuted batch cut in order (one gather, then views), without
    the "next" entry; each holds the same samples as gathering its indices from the full batch, and
    ClipPPOLoss computes the same terms on it as on the full entries."""
    from torch.testing import assert_close
    from torchrl.modules import set_recurrent_mode

    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of("algo=ppo", f"model={family}", "env=cartpole", *FAST, *PPO_FAST, "algo.minibatch_size=16")
    learner = make_learner(cfg, build_env(cfg.env, 0))
    assert learner.minibatch == scheme
    collector = make_collector(cfg, learner.policy, 50)
    data = next(iter(collector)).exclude("state_value", ("next", "state_value"))
    collector.shutdown()
    with torch.no_grad(), set_recurrent_mode(scheme == "rows"):  # as PPOLearner.update runs it
        learner.gae(data)
    torch.manual_seed(3)
    batches = list(learner._minibatches(data))
    torch.manual_seed(3)
    if scheme == "rows":
        whole = data
        size = int(cfg.algo.minibatch_rows)
    else:
        whole = data.reshape(-1)
        size = int(cfg.algo.minibatch_size)
    perm = torch.randperm(whole.shape[0])
    assert sorted(perm.tolist()) == list(range(whole.shape[0]))
    assert len(batches) == len(perm.split(size))
    for batch, idx in zip(batches, perm.split(size)):
        full = whole[idx] if scheme == "rows" else whole[idx].unsqueeze(-1)
        assert "next" not in batch.keys()
        assert set(batch.keys(True, True)) == set(full.exclude("next").keys(True, True))
        assert_close(batch.to_dict(), full.exclude("next").to_dict(), rtol=0, atol=0)
        with set_recurrent_mode(scheme == "rows"):
            torch.manual_seed(0)
            out = learner.loss(batch)
            torch.manual_seed(0)
            ref = learner.loss(full)
        for k in ("loss_objective", "loss_critic", "loss_entropy"):
            assert_close(out[k], ref[k], rtol=0, atol=0)


@pytest.mark.parametrize("family, scheme", [("osfd", "rows"), ("drqn", "rows"), ("osfd", "transitions")])
def test_ppo_rows_minibatches_train_through_time_from_unit_importance_weights(family, scheme):
    """algo.minibatch=rows runs the loss in recurrent mode (each row's state carried along the sequence
    from its first step, so gradients flow back through time), transitions in step mode (each step from
    its stored state); either way the first minibatch recomputes the collected log-probabilities
    (importance weights 1, nothing clipped). Before, the loss ran in the modules' default step mode for
    rows too: no BPTT, against the docs."""
    from torchrl.modules import recurrent_mode

    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of("algo=ppo", f"model={family}", "env=cartpole", *FAST, *PPO_FAST, f"algo.minibatch={scheme}",
                 "algo.epochs=1")
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 50)
    data = next(iter(collector))
    collector.shutdown()
    modes, outs = [], []
    forward = learner.loss.forward
    learner.loss.forward = lambda td: modes.append(recurrent_mode()) or outs.append(forward(td)) or outs[-1]
    learner.update(data, 50)
    assert modes and set(modes) == {scheme == "rows"}
    first = outs[0]
    assert first["clip_fraction"].item() == 0.0
    assert abs(first["kl_approx"].item()) < 1e-5
