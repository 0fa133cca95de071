"""The training config: checked whole before anything is built, one line per bad value, NaN/inf guards,
PPO's batch keys, the spiking families' shared defaults."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import Transform

from osfd_torchrl.algorithms.finite import check_batch, check_grad_norm, check_loss
from osfd_torchrl.errors import ConfigError, NonFiniteError
from osfd_torchrl.training.config import CONFIG_DIR, compose_config
from osfd_torchrl.training.validate import validate_config

ROOT = Path(__file__).parents[1]
TINY = ["env=cartpole", "model.hidden_sizes=[8]", "eval.episodes=1", "logger.progress=false",
        "logger.log_interval=50", "checkpoint.interval=0", "collector.frames_per_batch=50"]
Q_TINY = ["algo.init_random_frames=0", "algo.batch_size=16"]
PPO_TINY = ["algo.num_envs=2", "algo.rollout_len=25", "algo.epochs=1"]


def cfg_of(*overrides):
    return compose_config(*overrides)


# ---------------------------------------------------------------- every shipped config is valid

@pytest.mark.parametrize("algo", ["dqn", "ddqn", "sarsa", "ppo"])
def test_every_shipped_algo_model_and_env_kind_validates(algo):
    models = ["ann", "drqn", "osfd", "osfd_fixed", "qann", "snn"]
    for model in models:
        validate_config(cfg_of(f"algo={algo}", f"model={model}"))
    for env in ["smallGrid", "cartpole", "dmlab_seekavoid", "spiral"]:
        validate_config(cfg_of(f"algo={algo}", f"env={env}"))


@pytest.mark.parametrize("study", ["maze_dqn", "pacman_dqn", "maze_tau", "pacman_tau", "ppo", "maze_radius",
                                   "pacman_radius", "pacman_noise", "pacman_noise_contest", "dmlab_ppo",
                                   "first_edition/maze_dqn",
                                   "first_edition/pacman_small", "first_edition/ppo"])
def test_the_reproduction_study_configs_validate(study):
    validate_config(cfg_of(f"+reproduce={study}", "algo=ppo" if "ppo" in study else "algo=dqn"))


# ---------------------------------------------------------------- one line per bad value

BAD = [  # (overrides, the message's start, what it must say is allowed)
    ("total_frames=0", "total_frames=0", "an integer >= 1"),
    ("env.num_envs=0", "env.num_envs=0", "an integer >= 1"),
    ("model.backend=gpu", "model.backend=gpu", "one of auto, reference, fused"),
    ("model.synapse_backend=sparse", "model.synapse_backend=sparse", "one of auto, dense, event"),
    ("total_frames=-5", "total_frames=-5", "an integer >= 1"),
    ("total_frames=1e5", "total_frames=100000.0", "write 100000"),
    ("eval.episodes=-1", "eval.episodes=-1", "an integer >= 1"),
    ("eval.episodes=0", "eval.episodes=0", "an integer >= 1"),
    ("eval.max_steps=0", "eval.max_steps=0", "null or an integer >= 1"),
    ("checkpoint.interval=-1", "checkpoint.interval=-1", "an integer >= 0"),
    ("collector.workers=0", "collector.workers=0", "an integer >= 1"),
    ("collector.num_envs=0", "collector.num_envs=0", "an integer >= 1"),
    ("collector.frames_per_batch=0", "collector.frames_per_batch=0", "an integer >= 1"),
    ("algo.gamma=2", "algo.gamma=2", "a number in [0, 1]"),
    ("algo.lr=abc", "algo.lr=abc", "a number > 0"),
    ("algo.lr=0", "algo.lr=0", "a number > 0"),
    ("algo.batch_size=0", "algo.batch_size=0", "an integer >= 1"),
    ("algo.buffer_size=8", "algo.buffer_size=8", "an integer >= algo.batch_size (32)"),
    ("algo.train_every=0", "algo.train_every=0", "a number > 0"),
    ("algo.eps_end=1.5", "algo.eps_end=1.5", "a number in [0, 1]"),
    ("algo.target_update=polyak", "algo.target_update=polyak", "one of hard, soft"),
    ("algo.soft_update_tau=0", "algo.soft_update_tau=0", "a number in (0, 1]"),
    ("algo.loss=huber", "algo.loss=huber", "one of l2, l1, smooth_l1"),
    ("algo.replay.mode=all", "algo.replay.mode=all", "one of auto, single, slices"),
    ("algo.replay.mode=slices algo.replay.burn_in=8", "algo.replay.burn_in=8", "an integer in 0..7"),
    ("model=drqn algo.replay.mode=single", "model=drqn needs algo.replay.mode=slices", "LSTMModule"),
    ("env.max_steps=0", "env.max_steps=0", "null or an integer >= 1"),
    ("env.radius=5", "env.radius=5", "null or an integer in 1..4"),
    ("env.n_actions=6", "env.n_actions=6", "one of 4, 8"),
    ("env.task=bigMaze", "env.task=bigMaze", "one of u_shape"),
    ("env=smallGrid env.noise=1", "env.noise=1", "a number in [0, 1)"),
    ("env=smallGrid env.max_steps=null", "env.max_steps=null", "an integer >= 1"),
    ("env=smallGrid env.layout=nope", "env.layout=nope", "a layout name"),
    ("env=dmlab env.obs_size=32", "env.obs_size=32", "one of 64, 84"),
    ("threads=0", "threads=0", "an integer >= 1"),
    ("seed=-1", "seed=-1", "an integer in 0..4294967295"),
    ("device=tpu", "device=tpu", "one of cpu, cuda"),
    ("check_finite=maybe", "check_finite=maybe", "true or false"),
    ("logger.log_interval=0", "logger.log_interval=0", "an integer >= 1"),
    ("logger.backend=mlflow", "logger.backend=mlflow", "one of csv, tensorboard, wandb"),
    ("model=_lif", "model.family=???", "one of ann, qann"),
    ("model.threshold=0", "model.threshold=0", "a number > 0"),
    ("model.surrogate=relu", "model.surrogate=relu", "one of atan, sigmoid"),
    ("model.tau_min=0.95", "model.tau_min=0.95", "at most model.tau_max (0.9)"),
    ("model.tau_max=1.5", "model.tau_max=1.5", "a number in [0, 1]"),
    ("model=snn model.time_steps=0", "model.time_steps=0", "an integer >= 1"),
    ("model.hidden_sizes=[]", "model.hidden_sizes=[]", "a non-empty list of integers >= 1"),
    ("model.hidden_sizes=[32,0]", "model.hidden_sizes=[32, 0]", "a non-empty list of integers >= 1"),
    ("model.backbone=resnet", "model.backbone=resnet", "one of auto, mlp, grid, image"),
    ("model=ann +model.tau=0.5", "model.tau=0.5", "not an option of model.family=ann"),
    ("algo=ppo algo.epochs=0", "algo.epochs=0", "an integer >= 1"),
    ("algo=ppo algo.num_envs=0", "algo.num_envs=0", "an integer >= 1"),
    ("algo=ppo algo.gae_lambda=-0.1", "algo.gae_lambda=-0.1", "a number in [0, 1]"),
    ("algo=ppo algo.minibatch=all", "algo.minibatch=all", "one of auto, transitions, rows"),
    ("algo=ppo algo.continuous=true env=cartpole", "algo.continuous=true", "needs a maze env"),
    ("algo=ppo collector.num_envs=4", "collector.num_envs=4", "set algo.num_envs instead"),
    ("algo=ppo collector.frames_per_batch=1024", "collector.frames_per_batch=1024", "set algo.rollout_len=128"),
]


@pytest.mark.parametrize("overrides, start, allowed", BAD, ids=[b[0] for b in BAD])
def test_a_bad_value_is_one_line_naming_the_key_and_what_is_allowed(overrides, start, allowed):
    with pytest.raises(ConfigError) as err:
        validate_config(cfg_of(*overrides.split()))
    msg = str(err.value)
    assert msg.startswith(start) and allowed in msg and "\n" not in msg, msg


def test_validation_runs_before_anything_is_built_or_written(tmp_path, monkeypatch):
    import osfd_torchrl.train as entry

    def build_env(*args, **kwargs):
        raise AssertionError("an env was built before the config was checked")

    monkeypatch.setattr(entry, "build_env", build_env)
    with pytest.raises(ConfigError, match=r"^logger\.log_interval=0: "):
        entry.train(cfg_of("logger.log_interval=0"), tmp_path / "run")
    assert not (tmp_path / "run").exists()


CLI_BAD = [("algo.lr=abc", "algo.lr=abc: a number > 0"),
           ("total_frames=0", "total_frames=0: an integer >= 1"),
           ("device=tpu", "device=tpu: one of cpu, cuda"),
           ("algo=ppo collector.frames_per_batch=100", "collector.frames_per_batch=100: algo=ppo collects")]


@pytest.mark.parametrize("overrides, line", CLI_BAD, ids=[c[0] for c in CLI_BAD])
def test_the_cli_prints_one_error_line_and_exits_2(overrides, line, tmp_path):
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.train", *TINY, *overrides.split(),
                           f"hydra.run.dir={run}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith(f"error: {line}") and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert [ln for ln in lines if ln.startswith("error:")] == [lines[-1]]
    assert not (run / "config.yaml").exists()  # stopped before the run wrote anything of its own


# ---------------------------------------------------------------- PPO owns its batch shape

def test_ppo_sets_the_collector_keys_from_its_own_and_refuses_others():
    cfg = cfg_of("algo=ppo")
    assert cfg.collector.num_envs == cfg.algo.num_envs == 8 and cfg.collector.frames_per_batch is None
    cfg = cfg_of("algo=ppo", "algo.num_envs=2", "algo.rollout_len=25")
    assert cfg.collector.num_envs == 2
    validate_config(cfg)
    validate_config(cfg_of("algo=ppo", "algo.num_envs=2", "algo.rollout_len=25", "collector.frames_per_batch=50"))
    assert cfg_of("algo=dqn").collector.frames_per_batch == 100
    # Q-learning's env count is the env's default: 16 maze boards, 4 Pac-Man boards, one gym env
    assert [cfg_of("algo=dqn", e).collector.num_envs for e in ("env=u_shape", "env=mediumClassic", "env=cartpole")] \
        == [16, 4, 1]
    saved = OmegaConf.to_container(cfg_of("algo=ppo", "algo.num_envs=4"), resolve=True)  # what config.yaml shows
    assert saved["collector"]["num_envs"] == 4


def test_a_ppo_batch_is_num_envs_by_rollout_len():
    from osfd_torchrl.training.collectors import make_collector

    cfg = cfg_of("algo=ppo", "env=cartpole", "algo.num_envs=2", "algo.rollout_len=5")
    validate_config(cfg)
    collector = make_collector(cfg, None, 10)
    data = next(iter(collector))
    collector.shutdown()
    assert data.shape == torch.Size([2, 5])


# ---------------------------------------------------------------- the spiking families' shared defaults

SHARED = {"backbone": "auto", "hidden_sizes": [512, 512], "threshold": 1.0, "surrogate": "atan",
          "detach_reset": False, "backend": "auto", "synapse_backend": "auto",
          "init": "default", "init_rate": 0.1}  # init, init_rate: added with the adaptive-leak issue
MODELS = {  # the composed model nodes as they were before conf/model/_lif.yaml (every value, every family;
    # backend / synapse_backend are new since, with the defaults LIFCore had)
    "ann": {"family": "ann", "backbone": "auto", "hidden_sizes": [512, 512]},
    "drqn": {"family": "drqn", "backbone": "auto", "hidden_sizes": [512, 512]},
    "qann": {"family": "qann", **SHARED},
    "snn": {"family": "snn", **SHARED, "time_steps": 4, "tau": 0.5},
    "osfd_fixed": {"family": "osfd_fixed", **SHARED, "tau": 0.5},
    "osfd": {"family": "osfd", **SHARED, "psi": "synaptic", "tau_min": 0.1, "tau_max": 0.9, "beta": 5.0,
             "cos_center": 0.5, "tau_per_channel": False},  # psi and cos_center: added with the adaptive-leak issue
}


@pytest.mark.parametrize("family", sorted(MODELS))
def test_each_model_composes_to_the_same_values_as_before_the_shared_lif_file(family):
    assert OmegaConf.to_container(cfg_of(f"model={family}").model, resolve=True) == MODELS[family]


def test_the_spiking_families_take_their_shared_defaults_from_one_file():
    shared = OmegaConf.load(CONFIG_DIR / "model" / "_lif.yaml")
    assert {k: v for k, v in OmegaConf.to_container(shared).items() if k != "family"} == SHARED
    for family in ("qann", "snn", "osfd_fixed", "osfd"):
        own = OmegaConf.load(CONFIG_DIR / "model" / f"{family}.yaml")
        assert list(own.defaults) == ["_lif", "_self_"] and not set(own) & set(SHARED), family
    assert cfg_of("model=osfd", "model.threshold=0.5").model.threshold == 0.5  # overrides still reach them


# ---------------------------------------------------------------- ConfigError's home

def test_config_error_lives_in_errors_and_ppo_no_longer_imports_q_learning():
    import osfd_torchrl.algorithms as algorithms
    import osfd_torchrl.algorithms.q_learning as q_learning

    assert algorithms.ConfigError is ConfigError and q_learning.ConfigError is ConfigError
    tree = ast.parse((ROOT / "osfd_torchrl" / "algorithms" / "ppo.py").read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "q_learning" not in imported and "errors" in imported


# ---------------------------------------------------------------- check_finite

def _batch(shape=(2, 5)):
    return TensorDict({"observation": torch.zeros(*shape, 3), "action_value": torch.zeros(*shape, 2),
                       "is_init": torch.zeros(*shape, 1, dtype=torch.bool),
                       "next": {"observation": torch.zeros(*shape, 3), "reward": torch.zeros(*shape, 1)}}, shape)


def test_a_finite_batch_passes_even_where_its_sum_overflows():
    check_batch(_batch(), 10)
    data = _batch((4,))
    data["observation"].fill_(3e38)  # float32 sum overflows to inf; every value is finite
    check_batch(data, 4)


def test_a_nan_observation_is_named_with_its_frame_and_wins_over_what_the_network_made_of_it():
    data = _batch()  # [2 envs, 5 steps]: frames 1..10 in collection order (step-major)
    data["next", "observation"][1, 2, 0] = float("nan")  # env 1, step 2: frame 6
    data["observation"][1, 3] = float("nan")  # the same observation, one step later
    data["action_value"][1, 3] = float("nan")  # and what the network made of it
    with pytest.raises(NonFiniteError, match=r"non-finite \('next', 'observation'\) at frame 6 \(batch index "
                                             r"\[1, 2\] of the batch of frames 1\.\.10"):
        check_batch(data, 10)
    data = _batch()
    data["next", "reward"][0, 4] = float("inf")
    with pytest.raises(NonFiniteError, match=r"\('next', 'reward'\) at frame 9 .* 0 NaN, 1 inf"):
        check_batch(data, 10)


def test_a_nan_loss_or_gradient_norm_is_named_with_its_update():
    with pytest.raises(NonFiniteError, match=r"non-finite loss_critic=nan at update 7 \(frame 512\), before backward"):
        check_loss({"loss_objective": torch.tensor(0.5), "loss_critic": torch.tensor(float("nan"))}, 7, 512)
    with pytest.raises(NonFiniteError, match=r"gradient norm=inf at update 3"):
        check_grad_norm(torch.tensor(float("inf")), 3, 100)


def _learner_and_batch(algo, *overrides):
    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of(*TINY, f"algo={algo}", *(PPO_TINY if algo == "ppo" else Q_TINY), *overrides)
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 50)
    data = next(iter(collector))
    collector.shutdown()
    return learner, data


@pytest.mark.parametrize("algo, frame", [("dqn", 8), ("ppo", 15)])
def test_the_learners_stop_at_a_nan_observation(algo, frame):
    learner, data = _learner_and_batch(algo, "model=osfd")
    assert learner.check_finite  # the training entry point's make_learner turns it on
    data["observation"].view(-1, 4)[7, 0] = float("nan")  # dqn [50]: frame 8; ppo [2 envs, 25]: env 0, step 7
    with pytest.raises(NonFiniteError, match=rf"non-finite 'observation' at frame {frame} "):
        learner.update(data, 50)
    assert learner.updates == 0


@pytest.mark.parametrize("algo, broken, stop", [
    ("dqn", "readout", r"non-finite loss=nan at update 1 \(frame 50\), before backward"),
    # PPO's critic (a NaN actor is TorchRL's own error: its distribution refuses NaN logits)
    ("ppo", "module.1.readout", r"non-finite loss_\w+=nan at update 1 \(frame 50\), before backward"),
    # a NaN first synapse silences the layer (NaN >= threshold is false): Q stays finite, the gradient does not
    ("dqn", "synapses.0", r"non-finite gradient norm=nan at update 1 \(frame 50\), before the optimizer step"),
])
def test_the_learners_stop_at_a_nan_loss_or_gradient_before_it_reaches_the_weights(algo, broken, stop):
    learner, data = _learner_and_batch(algo, "model=osfd")
    params = dict(learner.policy.named_parameters())
    name = next(n for n in params if broken in n)
    with torch.no_grad():  # a broken network; the collected batch is finite
        params[name].fill_(float("nan"))
    others = {n: p.clone() for n, p in params.items() if n != name}
    with pytest.raises(NonFiniteError, match=stop):
        learner.update(data, 50)
    assert all(torch.equal(p, others[n]) for n, p in params.items() if n != name)  # no step was taken


def test_check_finite_false_leaves_the_learner_unguarded():
    learner, _ = _learner_and_batch("dqn", "model=ann", "check_finite=false")
    assert not learner.check_finite


class _NaNObservationAfter(Transform):
    """Writes NaN observations from the ``after``-th step on (a broken sensor)."""

    def __init__(self, after: int):
        super().__init__()
        self.after, self.steps = after, 0

    def _step(self, tensordict, next_tensordict):
        self.steps += 1
        if self.steps >= self.after:
            next_tensordict.set("observation", torch.full_like(next_tensordict.get("observation"), float("nan")))
        return next_tensordict


def test_training_stops_at_a_nan_observation_naming_the_key_and_frame(tmp_path, monkeypatch):
    import osfd_torchrl.train as entry

    build = entry.build_env

    def broken_env(*args, **kwargs):
        env = build(*args, **kwargs)
        env.append_transform(_NaNObservationAfter(30))
        return env

    monkeypatch.setattr(entry, "build_env", broken_env)
    with pytest.raises(NonFiniteError, match=r"non-finite \('next', 'observation'\) at frame 30 "):
        entry.train(cfg_of(*TINY, *Q_TINY, "model=osfd", "total_frames=200"), tmp_path / "run")
