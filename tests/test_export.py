"""NIR export (docs/design.md §7): the neuron mapping, the graph, the file's round trip, the families that are
refused, the frozen-tau approximation, and trained policies run back in snnTorch and Norse with the same
actions and membranes.

The reader tests skip (with the reason) where a reader is missing; `make install` installs them (Makefile).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

nir = pytest.importorskip("nir", reason="the nir extra is not installed (pip install -e '.[nir]')")


from osfd_torchrl import make_model  # noqa: E402
from osfd_torchrl.envs import make_env  # noqa: E402
from osfd_torchrl.errors import ConfigError  # noqa: E402
from osfd_torchrl.export import (  # noqa: E402
    core_to_nir,
    find_core,
    graph_differences,
    neuron_constants,
    read_nir,
    to_nir,
    write_nir,
)
from osfd_torchrl.export.__main__ import main as export_main  # noqa: E402
from osfd_torchrl.export.compare import policy_trace, reader_trace, record_observations  # noqa: E402
from osfd_torchrl.export.mapping import discrete_step, neuron_node  # noqa: E402
from osfd_torchrl.export.readers import OwnReader, load_reader  # noqa: E402
from osfd_torchrl.spiking.lif import lif_step  # noqa: E402
from osfd_torchrl.train import train  # noqa: E402
from osfd_torchrl.training.config import compose_config  # noqa: E402

ROOT = Path(__file__).parents[1]
STEPS = 200
TOL = 1e-5
FAST = ["total_frames=300", "seed=0", "model.hidden_sizes=[32,32]", "eval.episodes=2", "logger.progress=false",
        "logger.log_interval=100", "checkpoint.interval=0", "collector.frames_per_batch=50",
        "algo.init_random_frames=50", "algo.batch_size=16",
        "model.threshold=0.2"]  # at theta = 1 so short a training leaves the deeper layers silent (constant Q-values)
# the two exact families, one per path through the exporter: conv synapses (grid) and a flattened input (mlp)
RUNS = {"osfd_fixed": ["model=osfd_fixed", "model.backbone=grid"], "qann": ["model=qann", "model.backbone=mlp"],
        "osfd": ["model=osfd", "model.backbone=mlp"]}


def needs(reader: str):
    pytest.importorskip(reader, reason=f"reader {reader} is not installed (make install installs it)")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """DQN on Maze-U-shape, 300 frames, seed 0: one run per family in RUNS."""
    out = {}
    for family, overrides in RUNS.items():
        cfg = compose_config("algo=dqn", "env=maze", *overrides, *FAST)
        run_dir = tmp_path_factory.mktemp(f"run_{family}")
        train(cfg, run_dir)
        out[family] = run_dir
    return out


@pytest.fixture(scope="module")
def recorded(runs) -> dict[str, tuple]:
    """Per exact family: (core, observations [200, ...], is_init [200]) of the policy's greedy run in its
    evaluation env (episodes restart inside the record), and the graph read back from its file."""
    from osfd_torchrl.training.load import load_env, load_policy

    out = {}
    for family in ("osfd_fixed", "qann"):
        policy = load_policy(runs[family])
        obs, init = record_observations(load_env(runs[family]), policy, STEPS)
        path = write_nir(to_nir(runs[family]), runs[family] / "policy.nir")
        out[family] = (find_core(policy), obs, init, read_nir(path))
    return out


# ------------------------------------------------------------------ the mapping
@pytest.mark.parametrize("dt", [1e-4, 1.0, 0.01])
@pytest.mark.parametrize("tau", [0.0, 0.1, 0.5, 0.9, 0.99])
def test_one_euler_step_of_the_nir_neuron_is_our_step(tau, dt):
    c = neuron_constants(tau, dt)
    assert c["tau_syn"] == dt and math.isclose(c["tau_mem"], dt / (1 - tau)) and math.isclose(c["r"], 1 / (1 - tau))
    if dt == 1.0:  # the unit step: tau_mem = r = 1 / (1 - tau)
        assert math.isclose(c["tau_mem"], c["r"])
    for kind in ("cubalif", "lif"):
        node = neuron_node((3,), tau, threshold=1.0, dt=dt, kind=kind)
        syn_keep, syn_gain, leak, gain = discrete_step(node, dt)
        np.testing.assert_allclose(leak, tau, atol=1e-12)  # 1 - dt / tau_mem
        np.testing.assert_allclose(gain, 1.0, rtol=1e-12)  # dt * r / tau_mem
        np.testing.assert_allclose(syn_keep, 0.0, atol=1e-12)  # the synapse forgets in one step
        np.testing.assert_allclose(syn_gain, 1.0, rtol=1e-12)
        assert (node.v_leak == 0).all() and (node.v_threshold == 1.0).all() and (node.v_reset == 0).all()
        assert node.metadata["reset"] == "subtract" and node.metadata["threshold"] == "strict"


def test_a_leak_free_neuron_and_a_bad_step_are_refused():
    with pytest.raises(ConfigError, match="tau=1.0"):
        neuron_constants(1.0)
    with pytest.raises(ConfigError, match="dt=0"):
        neuron_constants(0.5, 0.0)
    core = make_model("osfd_fixed", (4,), 2, hidden_sizes=(8,), tau=1.0)
    with pytest.raises(ConfigError, match="tau=1.0"):
        to_nir(core)


def _one_layer(tau: float, weight, bias, threshold: float = 1.0, dt: float = 1e-4, kind: str = "cubalif"):
    nodes = {"input": nir.Input(np.array([weight.shape[1]])), "syn0": nir.Affine(weight, bias),
             "lif0": neuron_node((weight.shape[0],), tau, threshold, dt, kind),
             "output": nir.Output(np.array([weight.shape[0]]))}
    edges = [("input", "syn0"), ("syn0", "lif0"), ("lif0", "output")]
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata={"dt": dt, "time_steps": 1})


@pytest.mark.parametrize("reader", ["osfd_torchrl", "snntorch", "norse"])
def test_strict_threshold_and_soft_reset_in_every_reader(reader):
    """u_0 = theta exactly does not fire (strict); then 1.5, 1.25, 1.125 fire and keep the rest (soft reset)."""
    if reader != "osfd_torchrl":
        needs(reader)
    g = _one_layer(0.5, np.zeros((1, 1), np.float32), np.ones(1, np.float32))
    r = load_reader(reader, g)
    r.reset()
    ours_v, ours_s, got_v, got_s = None, [], [], []
    for _ in range(5):
        s, ours_v = lif_step(torch.ones(1, 1), ours_v, 0.5, 1.0)
        ours_s.append(float(s))
        got_s.append(float(r.decide(torch.zeros(1, 1))))
        got_v.append(float(r.membranes["lif0"]))
    assert ours_s == got_s == [0.0, 1.0, 1.0, 1.0, 1.0]
    np.testing.assert_allclose(got_v, [1.0, 0.5, 0.25, 0.125, 0.0625], atol=1e-6)


# ------------------------------------------------------------------ the graph and its file
def test_the_graph_holds_the_core_synapses_neurons_and_readout(recorded):
    core, _, _, g = recorded["osfd_fixed"]  # grid backbone: Conv -> Conv -> Flatten -> FC
    kinds = {n: type(node).__name__ for n, node in g.nodes.items()}
    assert kinds == {"input": "Input", "syn0": "Conv2d", "lif0": "CubaLIF", "syn1": "Conv2d", "lif1": "CubaLIF",
                     "flatten2": "Flatten", "syn2": "Affine", "lif2": "CubaLIF", "readout": "Affine",
                     "output": "Output"}
    assert sorted(g.edges) == sorted([("input", "syn0"), ("syn0", "lif0"), ("lif0", "syn1"), ("syn1", "lif1"),
                                      ("lif1", "flatten2"), ("flatten2", "syn2"), ("syn2", "lif2"),
                                      ("lif2", "readout"), ("readout", "output")])
    assert list(g.nodes["input"].input_type["input"]) == list(core.input_shape)
    assert list(g.nodes["output"].output_type["output"]) == [4]
    np.testing.assert_array_equal(g.nodes["syn0"].weight, core.synapses[0].weight.detach().numpy())
    np.testing.assert_array_equal(g.nodes["readout"].bias, core.readout.bias.detach().numpy())
    for i, shape in enumerate(core.layer_shapes):
        assert g.nodes[f"lif{i}"].tau_mem.shape == tuple(shape)
        np.testing.assert_allclose(g.nodes[f"lif{i}"].tau_mem, 1e-4 / (1 - core.tau))
    meta = g.metadata
    assert meta["family"] == "osfd_fixed" and bool(meta["exact"]) and meta["reset"] == "subtract"
    assert int(meta["time_steps"]) == 1 and not bool(meta["reset_every_decision"])

    _, _, _, q = recorded["qann"]  # mlp backbone on the [6, 3, 3] window: Flatten -> FC -> FC
    assert [type(q.nodes[n]).__name__ for n in ("flatten0", "syn0", "lif0", "syn1", "lif1")] == \
        ["Flatten", "Affine", "CubaLIF", "Affine", "CubaLIF"]
    assert q.metadata["family"] == "qann" and list(q.metadata["tau"]) == [0.0, 0.0]


def test_the_nir_file_round_trips_through_nir_read_unchanged(runs, tmp_path):
    graph = to_nir(runs["osfd_fixed"])
    nir.write(str(tmp_path / "a.nir"), graph)
    back = nir.read(str(tmp_path / "a.nir"))
    assert graph_differences(graph, back) == []
    for name, node in graph.nodes.items():  # every field, every array (values and dtypes), node metadata
        a, b = node.to_dict(), back.nodes[name].to_dict()
        assert set(a) == set(b), name
        for key in a:
            if isinstance(a[key], np.ndarray):
                assert a[key].dtype == np.asarray(b[key]).dtype and np.array_equal(a[key], b[key]), (name, key)
    nir.write(str(tmp_path / "b.nir"), back)  # and again: a read graph writes the same file contents
    assert graph_differences(back, nir.read(str(tmp_path / "b.nir"))) == []
    broken = nir.read(str(tmp_path / "a.nir"))
    broken.nodes["syn2"].weight[0, 0] += 1.0
    assert graph_differences(graph, broken) == ["syn2.weight differs"]


# ------------------------------------------------------------------ trained policies in the readers
@pytest.mark.parametrize("family", ["osfd_fixed", "qann"])
@pytest.mark.parametrize("reader", ["snntorch", "norse", "osfd_torchrl"])
def test_a_trained_policy_runs_back_in_the_reader_with_the_same_actions(recorded, family, reader):
    """200 recorded steps (an episode restart inside), one at a time, state kept: the greedy action at every
    step and the membranes (1e-5) and Q-values (1e-5) of every layer equal the policy's."""
    if reader != "osfd_torchrl":
        needs(reader)
    core, obs, init, graph = recorded[family]
    assert obs.shape[0] == STEPS and bool(init[0]) and int(init.sum()) >= 2, "the record holds an episode restart"
    ours = policy_trace(core, obs, init)
    theirs = reader_trace(load_reader(reader, graph), obs, init)
    assert torch.equal(ours.actions, theirs.actions), f"actions differ at {(ours.actions != theirs.actions).nonzero()}"
    assert (ours.outputs - theirs.outputs).abs().max() <= TOL
    for layer, (a, b) in enumerate(zip(ours.membranes, theirs.membranes)):
        assert (a - b.reshape(a.shape)).abs().max() <= TOL, f"layer {layer}"
    own = OwnReader(graph)  # the record is worth testing on: every layer fires, the policy changes its mind
    fired = dict.fromkeys(own.neurons, 0.0)
    for t in range(STEPS):
        if bool(init[t]):
            own.reset()
        own.decide(obs[t:t + 1])
        for n in fired:
            fired[n] += float(own.runner.spikes[n].mean()) / STEPS
    assert all(rate > 0.05 for rate in fired.values()), fired
    assert ours.actions.unique().numel() > 1


def test_snntorch_as_it_imports_resets_to_zero_which_is_not_our_neuron(recorded):
    """Why the snnTorch adapter switches the reset: as imported, every spike zeroes the membrane."""
    needs("snntorch")
    from snntorch.import_nir import import_from_nir

    core, obs, init, graph = recorded["osfd_fixed"]
    ours = policy_trace(core, obs, init)
    import contextlib
    import copy
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        net = import_from_nir(copy.deepcopy(graph))
    net.flatten2.start_dim = 1
    import snntorch.utils

    worst = 0.0
    for t in range(STEPS):
        if bool(init[t]):
            snntorch.utils.reset(net)
        net(obs[t:t + 1])
        worst = max(worst, float((net.lif0.mem[0] - ours.membranes[0][t]).abs().max()))
    assert worst > 1e-3


@pytest.mark.parametrize("reader", ["snntorch", "norse", "osfd_torchrl"])
def test_the_vanilla_snn_runs_its_time_steps_per_decision_in_the_reader(reader):
    """snn (T=4, no carry): the graph's metadata protocol (fresh state, 4 steps, mean) gives our Q-values."""
    if reader != "osfd_torchrl":
        needs(reader)
    env = make_env("maze:u_shape", radius=1, seed=3)
    net = make_model("snn", env.observation_spec["observation"].shape, 4, hidden_sizes=(48, 48), time_steps=4)
    with torch.no_grad():
        for name, p in net.named_parameters():
            if name.endswith("weight"):
                p.mul_(4.0)
    from tensordict.nn import TensorDictSequential
    from torchrl.modules import QValueModule

    obs, init = record_observations(env, TensorDictSequential(net, QValueModule(spec=env.action_spec)), 60)
    graph = to_nir(net)
    assert int(graph.metadata["time_steps"]) == 4 and bool(graph.metadata["reset_every_decision"])
    ours, theirs = policy_trace(net, obs, init), reader_trace(load_reader(reader, graph), obs, init)
    assert torch.equal(ours.actions, theirs.actions)
    assert (ours.outputs - theirs.outputs).abs().max() <= TOL  # mean of read-outs = read-out of the mean
    assert (ours.membranes[1] - theirs.membranes[1].reshape(ours.membranes[1].shape)).abs().max() <= TOL


def test_the_plain_lif_node_runs_in_snntorch_and_norse_refuses_it(recorded):
    core, obs, init, _ = recorded["qann"]
    graph = to_nir(core, neuron="lif")
    assert type(graph.nodes["lif0"]).__name__ == "LIF"
    ours = policy_trace(core, obs, init)
    theirs = reader_trace(load_reader("osfd_torchrl", graph), obs, init)
    assert torch.equal(ours.actions, theirs.actions)
    if __import__("importlib").util.find_spec("snntorch") is not None:
        theirs = reader_trace(load_reader("snntorch", graph), obs, init)
        assert torch.equal(ours.actions, theirs.actions) and (ours.outputs - theirs.outputs).abs().max() <= TOL
    if __import__("importlib").util.find_spec("norse") is not None:
        with pytest.raises(ConfigError, match="neuron='cubalif'"):
            load_reader("norse", graph)


def test_a_unit_time_step_graph_runs_in_norse_and_snntorch_refuses_it(recorded):
    core, obs, init, _ = recorded["osfd_fixed"]
    graph = to_nir(core, dt=1.0)
    np.testing.assert_allclose(graph.nodes["lif0"].tau_mem, 1 / (1 - core.tau))  # the unit-step values
    np.testing.assert_allclose(graph.nodes["lif0"].r, 1 / (1 - core.tau))
    ours = policy_trace(core, obs, init)
    assert torch.equal(ours.actions, reader_trace(load_reader("osfd_torchrl", graph), obs, init).actions)
    if __import__("importlib").util.find_spec("norse") is not None:
        theirs = reader_trace(load_reader("norse", graph), obs, init)
        assert torch.equal(ours.actions, theirs.actions) and (ours.outputs - theirs.outputs).abs().max() <= TOL
    if __import__("importlib").util.find_spec("snntorch") is not None:
        with pytest.raises(ConfigError, match="dt = 0.0001"):
            load_reader("snntorch", graph)


# ------------------------------------------------------------------ what NIR cannot say
def test_families_nir_cannot_say_are_refused_in_one_line():
    with pytest.raises(ConfigError, match="'ann' is not exported: .*no ReLU node"):
        to_nir(make_model("ann", (4,), 2, hidden_sizes=(8,)))
    with pytest.raises(ConfigError, match="'drqn' is not exported: NIR 1.0.8 has no LSTM node"):
        to_nir(make_model("drqn", (4,), 2, hidden_sizes=(8, 8)))
    adaptive = make_model("osfd", (4,), 2, hidden_sizes=(8,))
    with pytest.raises(ConfigError, match="adaptive leak .* has no NIR primitive; pass freeze_tau=True"):
        to_nir(adaptive)
    with pytest.raises(ConfigError, match="freeze_tau is for the adaptive leak"):
        to_nir(make_model("osfd_fixed", (4,), 2, hidden_sizes=(8,)), freeze_tau=True)
    with pytest.raises(ConfigError, match="pass env="):
        to_nir(adaptive, freeze_tau=True)
    frozen = to_nir(adaptive, freeze_tau=[0.3])  # given taus: exported, marked inexact
    assert not bool(frozen.metadata["exact"]) and list(frozen.metadata["freeze_tau"]["tau"]) == [0.3]
    np.testing.assert_allclose(frozen.nodes["lif0"].tau_mem, 1e-4 / 0.7)


def test_an_adaptive_run_without_freeze_tau_is_a_clear_cli_error(runs, capsys):
    assert export_main([str(runs["osfd"]), "--out", str(runs["osfd"] / "x.nir")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: model family 'osfd' is not exported exactly") and "--freeze-tau" in err
    assert "\n" not in err and not (runs["osfd"] / "x.nir").exists()


def test_freeze_tau_reports_how_often_the_frozen_policy_acts_like_the_adaptive_one(runs, capsys):
    out = runs["osfd"] / "frozen.nir"
    assert export_main([str(runs["osfd"]), "--freeze-tau", "--episodes", "2", "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    ft = result["freeze_tau"]
    assert 0.0 <= ft["action_agreement"] <= 1.0 and ft["episodes"] == 2 and ft["steps"] > 0
    assert result["exact"] is False and len(ft["tau"]) == 2 and all(0.1 <= t <= 0.9 for t in ft["tau"])
    g = read_nir(out)
    assert not bool(g.metadata["exact"]) and float(g.metadata["freeze_tau"]["action_agreement"]) == \
        ft["action_agreement"]
    for i, t in enumerate(ft["tau"]):
        np.testing.assert_allclose(g.nodes[f"lif{i}"].tau_mem, 1e-4 / (1 - t))
    # the same number by hand: the adaptive policy's greedy actions against the frozen graph's, episode by episode
    from osfd_torchrl.export.freeze import agreement, record_episodes
    from osfd_torchrl.training.load import load_env, load_policy

    policy = load_policy(runs["osfd"])
    core = find_core(policy)
    episodes = record_episodes(load_env(runs["osfd"]), policy, core, 2)
    assert agreement(core_to_nir(core, taus=ft["tau"]), episodes, core.out_key)["action_agreement"] == \
        ft["action_agreement"]


def test_freeze_tau_on_a_module_measures_in_the_env_it_is_given():
    env = make_env("maze:u_shape", radius=1, seed=0)
    core = make_model("osfd", env.observation_spec["observation"].shape, 4, hidden_sizes=(16,), threshold=0.2)
    graph = to_nir(core, freeze_tau=True, env=env, episodes=2, max_steps=30)  # the bare core: greedy over its Q
    ft = graph.metadata["freeze_tau"]
    assert ft["episodes"] == 2 and 2 <= ft["steps"] <= 60 and 0.0 <= ft["action_agreement"] <= 1.0
    assert 0.1 <= ft["tau"][0] <= 0.9 and not graph.metadata["exact"]


def test_cli_help_and_bad_arguments(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.export", "--help"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "--freeze-tau" in proc.stdout and "--verify" in proc.stdout
    assert export_main([str(tmp_path / "nope")]) == 2
    with pytest.raises(SystemExit) as exc:
        export_main([str(tmp_path), "--verify", "brian2"])
    assert exc.value.code == 2


def test_cli_exports_verifies_and_reads_back(runs, capsys):
    readers = [r for r in ("snntorch", "norse") if __import__("importlib").util.find_spec(r) is not None]
    args = [str(runs["qann"]), "--steps", "50", "--json", "--verify", ",".join(readers + ["osfd_torchrl"])]
    assert export_main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["round_trip"] == "identical" and Path(result["path"]).is_file()
    assert set(result["verify"]) == {*readers, "osfd_torchrl"}
    for r in result["verify"].values():
        assert r["action_agreement"] == 1.0 and r["max_abs_output"] <= TOL and max(r["max_abs_membrane"]) <= TOL
