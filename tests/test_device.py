"""``device``: cpu, cuda, cuda:N or auto. What follows it (networks, target networks, losses, replay storage,
collected batches), what does not (the envs, on the CPU), its one-line errors, a run trained on cuda read
back on a CPU-only machine, and the C++ kernel kept to CPU tensors.

On a machine without CUDA the CUDA path is checked on the CPU: through the real entry point with
``device=cpu`` / ``auto`` (and ``cuda`` where a GPU is present), and with the ``meta`` device standing in
for a second device where TorchRL can build on it (the Q-learners), so that a tensor left behind on
the CPU fails a test here and not only on a GPU.
"""

import contextlib
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torch.serialization as serialization
import yaml
from omegaconf import OmegaConf
from test_train import FAST, PPO_FAST, Q_FAST, cfg_of

import osfd_torchrl.train as entry
import osfd_torchrl.training.collectors as collectors
from osfd_torchrl import FAMILIES, make_model
from osfd_torchrl.errors import ConfigError
from osfd_torchrl.spiking import backend
from osfd_torchrl.training.builders import build_env, resolve_device
from osfd_torchrl.training.checkpoint import CHECKPOINT, REPLAY_PREFIX, load_checkpoint
from osfd_torchrl.training.validate import check_device, device_name, validate_config

ROOT = Path(__file__).parents[1]
HAS_CUDA = torch.cuda.is_available()
no_cuda = pytest.mark.skipif(HAS_CUDA, reason="this machine has CUDA: device=cuda is valid here")
META = torch.device("meta")


# ---------------------------------------------------------------- the value and its one-line errors

BAD = ["tpu", "cuda:x", "cuda:-1", "cuda:01", "CUDA", "cuda 0", "gpu", "0", "null", "[cpu]"]


@pytest.mark.parametrize("value", BAD)
def test_a_bad_device_is_one_line_naming_the_key_and_what_is_allowed(value):
    with pytest.raises(ConfigError) as err:
        validate_config(cfg_of(f"device={value}"))
    msg = str(err.value)
    assert msg.startswith("device=") and "one of cpu, cuda, cuda:N (N: a GPU index), auto" in msg, msg
    assert "\n" not in msg
    with pytest.raises(ConfigError, match="one of cpu, cuda"):  # the spelling is checked wherever it is read
        validate_config(cfg_of(f"device={value}"), device_here=False)


@no_cuda
@pytest.mark.parametrize("value", ["cuda", "cuda:0", "cuda:3"])
def test_cuda_without_cuda_is_one_line_saying_so(value):
    with pytest.raises(ConfigError) as err:
        validate_config(cfg_of(f"device={value}"))
    msg = str(err.value)
    assert msg.startswith(f"device={value}: ") and "\n" not in msg, msg
    assert "CUDA is not available on this machine (torch.cuda.is_available() is false" in msg and "device=auto" in msg
    validate_config(cfg_of(f"device={value}"), device_here=False)  # a cuda run's config, read here


def test_auto_resolves_to_cuda_where_available_else_cpu(monkeypatch):
    assert device_name("auto") == ("cuda" if HAS_CUDA else "cpu")
    assert device_name("cpu") == "cpu" and check_device("cuda:12") == "cuda:12"
    # a machine with two GPUs, as torch reports it: auto picks cuda, cuda:1 exists, cuda:2 does not
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert device_name("auto") == "cuda" and device_name("cuda") == "cuda" and device_name("cuda:1") == "cuda:1"
    with pytest.raises(ConfigError, match=r"^device=cuda:2: this machine has 2 CUDA devices \(cuda:0\.\.cuda:1\)$"):
        device_name("cuda:2")
    cfg = cfg_of("device=auto")
    assert resolve_device(cfg) == torch.device("cuda") and cfg.device == "cuda"  # written back, as config.yaml has it
    cfg = cfg_of("device=cpu")
    assert resolve_device(cfg) == torch.device("cpu") and cfg.device == "cpu"


@no_cuda
def test_the_cli_with_device_cuda_on_a_cpu_only_machine_prints_one_line_and_exits_2(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.train", "device=cuda", "env=cartpole",
                           "total_frames=100", "logger.progress=false", f"hydra.run.dir={run}"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: device=cuda: "), lines[-1]
    assert "CUDA is not available on this machine" in lines[-1], lines[-1]
    assert [ln for ln in lines if ln.startswith("error:")] == [lines[-1]] and "Traceback" not in proc.stderr
    assert not (run / "config.yaml").exists()


# ---------------------------------------------------------------- the real entry point: everything on cfg.device

def _tensors(module: torch.nn.Module):
    yield from module.named_parameters()
    yield from module.named_buffers()


def _learner_tensors(learner):
    """(name, tensor) for every parameter and buffer the learner trains or acts with."""
    out = [(f"loss.{n}", t) for n, t in _tensors(learner.loss)]  # networks, target parameters, estimator
    out += [(f"policy.{n}", t) for n, t in _tensors(learner.policy)]  # the acting modules (exploration too)
    target = getattr(learner.loss, "_target_net", None)  # LeanDQNLoss's bound copy, outside the module tree
    if target is not None:
        out += [(f"target_net.{n}", t) for n, t in _tensors(target)]
    if hasattr(learner, "gae"):
        out += [(f"gae.{n}", t) for n, t in _tensors(learner.gae)]
    for i, state in enumerate(learner.optim.state.values()):
        out += [(f"optim.state{i}.{k}", v) for k, v in state.items() if isinstance(v, torch.Tensor) and v.dim()]
    return out


RUNS = {
    "dqn": ["algo=dqn", "model=osfd", "env=u_shape", "total_frames=300", *Q_FAST],
    "ddqn-slices": ["algo=ddqn", "model=drqn", "env=cartpole", "total_frames=200", "algo.replay.half_state=true",
                    *Q_FAST],
    "ppo": ["algo=ppo", "model=osfd", "env=u_shape", "total_frames=100", *PPO_FAST],
}
DEVICES = ["cpu", "auto", pytest.param("cuda", marks=pytest.mark.skipif(not HAS_CUDA, reason="no CUDA here"))]


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("run", list(RUNS))
def test_every_parameter_buffer_stored_and_collected_tensor_is_on_cfg_device(run, device, tmp_path, monkeypatch):
    seen = {}
    make_learner = entry.make_learner

    def recording_learner(cfg, env, *args, **kwargs):
        learner = make_learner(cfg, env, *args, **kwargs)
        update = learner.update

        def recording_update(data, frames):
            seen.setdefault("batches", []).append({k: v.device for k, v in data.items(True, True)})
            return update(data, frames)

        learner.update = recording_update
        seen["learner"] = learner
        return learner

    monkeypatch.setattr(entry, "make_learner", recording_learner)
    entry.train(cfg_of(*RUNS[run], *FAST, f"device={device}"), tmp_path)
    expected = torch.device(device_name(device))
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved["device"] == expected.type  # device=auto: the saved config records the device it picked

    learner = seen["learner"]
    tensors = _learner_tensors(learner)
    assert any(n.startswith("optim.") for n, _ in tensors) and len(tensors) > 10
    if run != "ppo":
        assert any(n.startswith("loss.target_value_network_params") for n, _ in tensors)
        assert any(n.startswith("target_net.") for n, _ in tensors)  # the target pass ran
    wrong = [f"{n} on {t.device}" for n, t in tensors if t.device.type != expected.type]
    assert not wrong, wrong
    assert seen["batches"] and all(d.type == expected.type for b in seen["batches"] for d in b.values())
    if run != "ppo":
        storage = learner.buffer.storage
        assert torch.device(storage.device).type == expected.type and len(storage) > 0
        assert all(v.device.type == expected.type for v in storage[: len(storage)].values(True, True))
    assert (tmp_path / "eval.json").exists()
    if "osfd" in RUNS[run][1]:  # spiking: the membrane samples are saved from the CPU, whatever trained
        for name in ("membranes.pt", "membranes_training.pt"):
            saved = torch.load(tmp_path / name, weights_only=True)
            flat = [v for d in saved.values() for v in (d.values() if isinstance(d, dict) else [d])]
            assert flat and all(v.device.type == "cpu" for v in flat), name


@contextlib.contextmanager
def _no_meta_is_set_to():
    """TorchRL's target updaters call ``Tensor.is_set_to``, which has no meta kernel: answer it by identity."""
    orig = torch.Tensor.is_set_to
    torch.Tensor.is_set_to = lambda self, other: (self is other) if self.is_meta else orig(self, other)
    try:
        yield
    finally:
        torch.Tensor.is_set_to = orig


@pytest.mark.parametrize("overrides", [["algo=dqn", "model=osfd", "env=u_shape"],
                                       ["algo=sarsa", "model=qann", "env=cartpole"],
                                       ["algo=ddqn", "model=drqn", "env=cartpole", "algo.target_update=soft"],
                                       ["algo=ddqn", "model=osfd", "env=smallGrid", "algo.replay.mode=slices"]],
                         ids=["dqn-osfd-maze", "sarsa-qann", "ddqn-drqn-soft", "ddqn-osfd-grid-slices"])
def test_a_q_learner_built_on_a_second_device_has_nothing_left_on_the_cpu(overrides):
    """``meta`` stands in for cuda: every parameter and buffer, the replay storage and the action spec
    follow the device, and the networks moved before the loss was built, so that the loss's online
    parameters are the module's own (moving the loss afterwards would give it copies)."""
    cfg = cfg_of(*overrides, *FAST, *Q_FAST)
    entry.resolve_backbone(cfg)
    env = build_env(cfg.env, 0, entry.collector_envs(cfg))
    with _no_meta_is_set_to():
        learner = entry.make_learner(cfg, env, device=META)
    wrong = [f"{n} on {t.device}" for n, t in _learner_tensors(learner) if t.device != META]
    assert not wrong, wrong
    assert torch.device(learner.buffer.storage.device) == META
    assert learner.explore.spec["action"].device == META  # random actions are drawn on the device
    loss = learner.loss
    online = list(loss.value_network_params.values(True, True))
    assert {id(p) for p in online} == {id(p) for p in loss.value_network.parameters()}
    assert {id(p) for p in learner.optim.param_groups[0]["params"]} == {id(p) for p in online}


def test_the_collector_steps_the_envs_on_the_cpu_and_the_policy_on_cfg_device(monkeypatch):
    got = {}

    class Recorder:
        def __init__(self, env, policy, **kwargs):
            got.update(kwargs)

    cfg = cfg_of("algo=dqn", "env=cartpole", *FAST)
    monkeypatch.setattr(collectors, "Collector", Recorder)
    collectors.make_collector(cfg, policy=None, remaining=100, env=object())
    assert not {"device", "env_device", "policy_device", "storing_device"} & set(got)  # cpu: TorchRL's defaults
    monkeypatch.setattr(collectors, "resolve_device", lambda cfg: META)  # a second device
    collectors.make_collector(cfg, policy=None, remaining=100, env=object())
    assert (got["env_device"], got["policy_device"], got["storing_device"]) == ("cpu", META, META)


# ---------------------------------------------------------------- a run trained on cuda, read on a CPU-only machine

@contextlib.contextmanager
def _saved_as_on_cuda():
    """``torch.save`` tags every CPU storage ``cuda:0``, as a run on a GPU writes its files: loading such a
    file without ``map_location`` fails on a machine without CUDA."""
    def tag(storage):
        return "cuda:0" if storage.device.type == "cpu" else None

    serialization.register_package(0, tag, lambda obj, location: None)
    try:
        yield
    finally:
        serialization._package_registry[:] = [e for e in serialization._package_registry if e[1] is not tag]


@pytest.fixture(scope="module")
def cuda_run(tmp_path_factory):
    """A finished DQN run (with its replay buffer) whose config.yaml says device=cuda and whose files are
    tagged as a GPU run writes them."""
    run = tmp_path_factory.mktemp("cuda_run")
    torch.manual_seed(0)
    entry.train(cfg_of("algo=dqn", "model=osfd", "env=u_shape", "total_frames=200", *FAST, *Q_FAST,
                       "checkpoint.replay_buffer=true"), run)
    originals = {}
    for path in [run / CHECKPOINT, *run.glob(f"{REPLAY_PREFIX}*.pt")]:
        originals[path.name] = state = torch.load(path, weights_only=True)
        with _saved_as_on_cuda():
            torch.save(state, path)
    saved = OmegaConf.load(run / "config.yaml")
    saved.device = "cuda"
    (run / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    return run, originals


@no_cuda
def test_the_cuda_run_fixture_really_needs_map_location(cuda_run):
    run, _ = cuda_run
    with pytest.raises(RuntimeError, match="Attempting to deserialize object on a CUDA device"):
        torch.load(run / CHECKPOINT, weights_only=True)


def test_a_checkpoint_written_on_cuda_loads_into_a_cpu_learner(cuda_run):
    run, originals = cuda_run
    cfg = cfg_of("algo=dqn", "model=osfd", "env=u_shape", *FAST, *Q_FAST, "checkpoint.replay_buffer=true")
    entry.resolve_backbone(cfg)
    env = build_env(cfg.env, 0, entry.collector_envs(cfg))
    learner = entry.make_learner(cfg, env, device="cpu")
    counters = load_checkpoint(run, learner, replay=True)
    assert counters["frames"] == originals[CHECKPOINT]["counters"]["frames"]
    for k, v in originals[CHECKPOINT]["learner"]["loss"].items():
        assert torch.equal(learner.loss.state_dict()[k], v), k
    assert len(learner.buffer) == originals[CHECKPOINT]["replay"]["items"] > 0
    assert learner.buffer.storage[0]["observation"].device.type == "cpu"


def test_load_policy_of_a_cuda_run_on_a_cpu_only_machine(cuda_run):
    from torchrl.modules.utils import get_primers_from_module

    from osfd_torchrl.training.load import load_env, load_policy

    run, originals = cuda_run
    policy = load_policy(run)  # default: the CPU, whatever the run trained on
    assert policy.device == torch.device("cpu") and policy.config.device == "cuda"
    assert {p.device.type for p in policy.parameters()} == {"cpu"}
    saved = originals[CHECKPOINT]["learner"]["loss"]
    weights = dict(policy.policy.named_parameters())
    assert weights and all(torch.equal(w, saved[f"value_network_params.{n}"]) for n, w in weights.items())
    env = load_env(run)
    env.append_transform(get_primers_from_module(policy))
    data = env.rollout(20, policy, break_when_any_done=True)
    assert data["action"].device.type == "cpu" and data.shape[-1] >= 1
    assert load_policy(run, device="auto").device == torch.device(device_name("auto"))
    with pytest.raises(ConfigError, match=r"^device=tpu: one of cpu, cuda"):
        load_policy(run, device="tpu")
    if not HAS_CUDA:
        with pytest.raises(ConfigError, match=r"^device=cuda: .*CUDA is not available on this machine"):
            load_policy(run, device="cuda")


def test_a_run_trained_on_cuda_resumes_on_a_cpu_only_machine_with_device_cpu(cuda_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(cuda_run[0], run)
    result = entry.train(cfg_of("algo=dqn", "model=osfd", "env=u_shape", "total_frames=300", *FAST, *Q_FAST,
                                "checkpoint.replay_buffer=true", "device=cpu", "resume=true"), run)
    assert result["frames"] >= 300


# ---------------------------------------------------------------- the C++ kernel: CPU float32 tensors only

def _state_td(model, device, batch=2):
    from tensordict import TensorDict

    td = TensorDict({"observation": torch.randn(batch, *model.input_shape, device=device),
                     "is_init": torch.ones(batch, 1, dtype=torch.bool, device=device)}, [batch], device=device)
    for k in model.state_keys:
        td[k] = torch.zeros(batch, *model._state_shapes[k], device=device)
    return td


@pytest.mark.parametrize("backbone, shape", [("mlp", (8,)), ("grid", (3, 5, 5))])
def test_a_core_on_another_device_runs_the_reference_path(backbone, shape, monkeypatch):
    import osfd_torchrl.modules.lif_core as lif_core

    calls = []
    for name in ("fused_stack_step", "fused_stack_train_step", "fused_layer_step", "reference_layer_step"):
        fn = getattr(lif_core, name)
        monkeypatch.setattr(lif_core, name, lambda *a, _fn=fn, _name=name, **k: calls.append(_name) or _fn(*a, **k))
    model = make_model("osfd", shape, 4, hidden_sizes=(16, 16), backbone=backbone)
    if backend.unavailable_reason() is None:  # the control: on the CPU the same core runs the kernel
        with torch.no_grad():
            model(_state_td(model, "cpu"))
        model(_state_td(model, "cpu"))
        assert calls == ["fused_stack_step", "fused_stack_train_step"], calls
    calls.clear()
    model = model.to(META)
    assert not backend.can_fuse(torch.zeros(2, device=META))
    with torch.no_grad():
        out = model(_state_td(model, META))
    model(_state_td(model, META))
    assert out["action_value"].device == META and out["next", model.membrane_key].device == META
    assert calls and set(calls) == {"reference_layer_step"}, calls
    if backend.unavailable_reason() is None:  # backend="auto" (above) falls back; an explicit "fused" refuses
        strict = make_model("osfd", shape, 4, hidden_sizes=(16, 16), backbone=backbone, backend="fused").to(META)
        with pytest.raises(RuntimeError, match="the kernel takes float32 CPU tensors, got torch.float32 on meta"):
            strict(_state_td(strict, META))


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_acts_and_trains_on_a_second_device(family):
    """On ``meta`` (standing in for cuda) a step-mode call and a replayed ``[N, 1]`` forward + backward
    create no tensor on the CPU: a CPU tensor mixed in would raise here."""
    from tensordict import TensorDict
    from torchrl.modules import set_recurrent_mode
    from torchrl.modules.utils import get_primers_from_module

    model = make_model(family, (8,), 4, hidden_sizes=(16, 16), **({"time_steps": 2} if family == "snn" else {}))
    model = model.to(META)
    primer = get_primers_from_module(model, warn=False)

    def inputs(*batch):
        td = TensorDict({"observation": torch.randn(*batch, 8, device=META),
                         "is_init": torch.ones(*batch, 1, dtype=torch.bool, device=META)}, list(batch))
        for key, spec in (primer.primers.items() if primer is not None else []):  # the state keys, unbatched
            td[key] = torch.zeros(*batch, *spec.shape, device=META)
        return td

    with torch.no_grad():
        out = model(inputs(3))
    assert out["action_value"].device == META and out["action_value"].shape == (3, 4)
    with set_recurrent_mode(True):  # a replay sample [N, 1] (meta tensors have no values to branch on)
        out = model(inputs(3, 1))
    out["action_value"].sum().backward()
    grads = [p.grad for p in model.parameters()]
    assert grads and all(g is not None and g.device == META for g in grads)
