"""What users see of the leak: tau quantiles, firing and a trace per LIF layer in the evaluation, exactly
the tau the policy acted with, no energy counted for the replay, and the report's table and figure."""

import json
import warnings

import pytest
import torch
from test_report import make_run

from osfd_torchrl import make_model
from osfd_torchrl.envs import make_env
from osfd_torchrl.modules.diagnostics import trajectory_activity
from osfd_torchrl.report.plots import leak_trace_plot
from osfd_torchrl.report.tables import leak_table
from osfd_torchrl.training.evaluate import QUANTILES, evaluate, metered_evaluation


@pytest.fixture(scope="module")
def policy_and_env():
    from tensordict.nn import TensorDictSequential
    from torchrl.modules import QValueModule

    warnings.filterwarnings("ignore")
    torch.manual_seed(0)
    env = make_env("maze:s_shape", num_envs=1, seed=3, radius=1, max_steps=40)
    core = make_model("osfd", env.observation_spec["observation"].shape[-3:], 4, backbone="grid")
    from osfd_torchrl.models.firing_init import calibrate_firing

    obs = env.rollout(64, break_when_any_done=False)["observation"].reshape(-1, *core.input_shape)
    calibrate_firing(core, obs)
    return TensorDictSequential(core, QValueModule(spec=env.action_spec)), core


def test_the_evaluation_records_each_layers_tau_quantiles_firing_and_trace(policy_and_env):
    policy, core = policy_and_env
    env = make_env("maze:s_shape", num_envs=1, seed=3, radius=1, max_steps=40)
    result = evaluate(env, policy, 2)
    layers = result["layers"]["lif"]
    assert set(layers) == {"l0", "l1", "l2"}
    for v in layers.values():
        q = v["tau_quantiles"]
        assert list(q) == [f"q{int(p * 100):02d}" for p in QUANTILES]
        assert core.tau_min <= q["q05"] <= q["q50"] <= q["q95"] <= core.tau_max
        assert 0.0 < v["rate_mean"] < 1.0 and len(v["trace_tau"]) == result["lengths"][0]
    json.dumps(result)  # eval.json must hold it


def test_the_recorded_trace_is_the_tau_the_policy_acted_with(policy_and_env):
    """Replaying each step from its stored state gives the same tau as stepping the episode afresh."""
    policy, core = policy_and_env
    env = make_env("maze:s_shape", num_envs=1, seed=3, radius=1, max_steps=40)
    trace = evaluate(env, policy, 1)["layers"]["lif"]["l0"]["trace_tau"]
    env = make_env("maze:s_shape", num_envs=1, seed=3, radius=1, max_steps=40)
    from torchrl.modules.utils import get_primers_from_module

    env.append_transform(get_primers_from_module(policy))
    from torchrl.envs import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(100, policy, break_when_any_done=True)
    stepped = trajectory_activity(core, data["observation"].reshape(-1, *core.input_shape))[0]["tau"]
    assert trace == [round(v, 3) for v in stepped.tolist()]


def test_the_replay_for_the_summary_costs_no_energy(policy_and_env):
    policy, _ = policy_and_env
    env = make_env("maze:s_shape", num_envs=1, seed=3, radius=1, max_steps=40)
    result, _ = metered_evaluation(env, policy, 2)
    assert result["energy"]["decisions"] == sum(result["lengths"])  # one per step acted, none replayed
    assert "layers" in result


def test_the_report_tables_and_draws_the_leak_of_each_cell(tmp_path):
    layers = {"lif": {f"l{i}": {"tau_mean": 0.5, "tau_quantiles": {"q05": 0.2, "q25": 0.4, "q50": 0.5,
                                                                      "q75": 0.6, "q95": 0.8},
                                "rate_mean": 0.1, "trace_tau": [0.2, 0.8, 0.5], "trace_rate": [0.1, 0.2, 0.1]}
                      for i in range(2)}}
    from osfd_torchrl.report.collect import find_runs

    for seed in range(2):
        d = make_run(tmp_path / "runs", f"osfd{seed}", seed=seed, ret=0.5)
        ev = json.loads((d / "eval.json").read_text())
        ev["layers"] = layers
        (d / "eval.json").write_text(json.dumps(ev))
    make_run(tmp_path / "runs", "ann0", family="ann", ret=1.0)
    runs = find_runs(tmp_path / "runs")
    table = leak_table(runs)
    assert "| maze-u_shape r=1 | dqn-osfd | lif l0 | 0.20 | 0.50 | 0.80 | 0.60 | 0.100 | 2 |" in table
    assert "dqn-ann" not in table
    assert leak_trace_plot(runs, tmp_path / "leak.png") and (tmp_path / "leak.png").stat().st_size > 0
    assert leak_table([r for r in runs if r.config["model"]["family"] == "ann"]) is None
