"""A spiking network that fires from its first step (``model.init=firing``), and a warning when it does not."""

import sys
from pathlib import Path

import pytest
import torch

from osfd_torchrl import make_model
from osfd_torchrl.envs import make_env
from osfd_torchrl.errors import ConfigError
from osfd_torchrl.models.firing_init import calibrate_firing, fresh_rates, init_network
from osfd_torchrl.modules.diagnostics import find_cores, trajectory_activity
from osfd_torchrl.training.builders import build_env
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.learner import init_observations, make_learner
from osfd_torchrl.training.validate import validate_config

ROOT = Path(__file__).parents[1]
BAND = (0.02, 0.5)  # the firing band every layer of a fresh calibrated net lies in, carried over an episode


def _observations(name: str, steps: int = 300, **kw) -> torch.Tensor:
    env = make_env(name, num_envs=1, seed=0, **kw)
    torch.manual_seed(0)
    td = env.rollout(steps, break_when_any_done=False)
    return td["observation"].reshape(steps, *td["observation"].shape[-3:])


@pytest.mark.parametrize("name, n_actions", [("maze:s_shape", 4), ("pacman:mediumClassic", 5)])
def test_a_fresh_grid_net_fires_in_every_layer_within_the_band(name, n_actions):
    obs = _observations(name, radius=1)
    torch.manual_seed(1)
    core = make_model("osfd", obs.shape[1:], n_actions, backbone="grid")
    default = [a["rate"].mean().item() for a in trajectory_activity(core, obs)]
    assert min(default) < BAND[0]  # PyTorch's init: deeper layers silent (the problem this init solves)
    calibrate_firing(core, obs[:256], rate=0.1)
    for rate in fresh_rates(core, obs[:256]):
        assert rate == pytest.approx(0.1, abs=0.01)  # one quantile: exact on the calibration batch
    carried = [a["rate"].mean().item() for a in trajectory_activity(core, obs)]
    assert all(BAND[0] <= r <= BAND[1] for r in carried), carried


def test_calibration_scales_weight_and_bias_by_one_factor_per_layer():
    torch.manual_seed(0)
    core = make_model("snn", (8,), 2, hidden_sizes=(16, 16))
    before = [(s.weight.clone(), s.bias.clone()) for s in core.synapses]
    factors = calibrate_firing(core, torch.rand(64, 8), rate=0.2)
    assert len(factors) == 2
    for (w, b), syn, f in zip(before, core.synapses, factors):
        torch.testing.assert_close(syn.weight, w * f)
        torch.testing.assert_close(syn.bias, b * f)


def test_calibration_refuses_what_no_scale_can_fix():
    core = make_model("osfd", (8,), 2, hidden_sizes=(16,))
    with torch.no_grad():
        core.synapses[0].bias.fill_(-1.0)
    with pytest.raises(ValueError, match="layer 0 cannot fire at rate 0.1"):
        calibrate_firing(core, torch.zeros(16, 8), rate=0.1)
    with pytest.raises(ValueError, match=r"rate must lie in \(0, 1\)"):
        calibrate_firing(core, torch.rand(16, 8), rate=1.0)
    with pytest.raises(ValueError, match="per-sample shape"):
        calibrate_firing(core, torch.rand(16, 9))


def test_default_init_warns_once_per_core_with_a_silent_layer():
    obs = _observations("maze:s_shape", radius=1)
    torch.manual_seed(1)
    core = make_model("osfd", obs.shape[1:], 4, backbone="grid")
    lines = init_network(core, obs, "default", name="Q-network")
    assert len(lines) == 1 and "silent at init" in lines[0] and "model.init=firing" in lines[0]
    assert init_network(core, obs, "firing") == []


def _cfg(*overrides):
    return compose_config(*overrides)


def test_ppo_calibrates_actor_and_critic_on_the_runs_own_observations():
    cfg = _cfg("algo=ppo", "model=osfd", "env=s_shape", "model.init=firing", "algo.num_envs=2")
    validate_config(cfg)
    env = build_env(cfg.env, cfg.seed, 2)
    obs = init_observations(cfg)
    assert obs.shape[0] == 256 and torch.equal(obs, init_observations(cfg))  # seeded: the same every time
    learner = make_learner(cfg, env, init_obs=obs)
    cores = find_cores(learner.actor) + find_cores(learner.critic)
    assert [c.state_prefix for c in cores] == ["actor", "critic"]
    trained = {id(p) for p in learner.trainable}
    for core in cores:
        assert all(r == pytest.approx(0.1, abs=0.01) for r in fresh_rates(core, obs))
        assert all(id(s.weight) in trained for s in core.synapses if hasattr(s, "weight"))  # what the loss trains


def test_init_observations_leave_the_global_random_state_as_it_was():
    cfg = _cfg("model=osfd", "env=s_shape")
    torch.manual_seed(5)
    init_observations(cfg)
    after = torch.rand(3)
    torch.manual_seed(5)
    assert torch.equal(after, torch.rand(3))


@pytest.mark.parametrize("override, message", [("model.init=lsuv", "model.init=lsuv"),
                                               ("model.init_rate=0", "model.init_rate=0")])
def test_bad_init_values_are_refused_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        validate_config(_cfg("model=osfd", override))


def test_the_cli_warns_in_one_line_about_a_silent_layer_and_not_after_calibration(tmp_path):
    import subprocess

    common = ["env=s_shape", "model=osfd", "total_frames=112", "algo.init_random_frames=50", "eval.episodes=1",
              "logger.progress=false", "checkpoint.interval=0"]
    runs = {}
    for init in ("default", "firing"):
        proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.train", *common, f"model.init={init}",
                               f"hydra.run.dir={tmp_path / init}"], cwd=ROOT, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[init] = [line for line in proc.stderr.splitlines() if "silent at init" in line]
    assert len(runs["default"]) == 1 and runs["default"][0].startswith("warning: Q-network (lif): LIF layer(s)")
    assert runs["firing"] == []
