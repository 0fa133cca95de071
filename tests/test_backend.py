"""Which implementation runs a core: explicit backends, the neuron's one config, the synapse cost
model's rule, empty batches, and the kernel's build (cache name, stale locks, missing tools)."""

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from helpers import KernelSpy as _Spy
from helpers import requires_kernel
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from osfd_torchrl import make_model
from osfd_torchrl.modules import LIFCore
from osfd_torchrl.modules.td_access import fast_get, fast_set
from osfd_torchrl.spiking import LIFParameters
from osfd_torchrl.spiking import backend as B

pytestmark = pytest.mark.core

SPIKING = [("qann", {}), ("snn", {"time_steps": 2}), ("osfd_fixed", {}), ("osfd", {})]


def _td(core, batch, obs=6):
    td = TensorDict({"observation": torch.randn(*batch, obs), "is_init": torch.zeros(*batch, 1, dtype=torch.bool)},
                    batch)
    for k in core.state_keys:
        td[k] = torch.randn(*batch, *core._state_shapes[k])
    return td




# ------------------------------------------------------------------ the neuron's one config
def test_printed_core_shows_its_backend_and_neuron_config():
    core = make_model("osfd", (6,), 2, hidden_sizes=(8,), beta=3.0, backend="reference")
    text = repr(core)
    assert "params=LIFParameters(threshold=1.0, tau=0.5, adaptive=True, tau_min=0.1, tau_max=0.9, beta=3.0" in text
    assert "backend='reference'" in text and "synapse_backend='auto'" in text
    assert "surrogate=ATan(alpha=2.0)" in text and "in_keys=" in text


def test_neuron_constants_are_read_only_on_the_core():
    core = make_model("osfd_fixed", (6,), 2, hidden_sizes=(8,), tau=0.3)
    assert core.tau == 0.3 and core.params.tau == 0.3 and not core.adaptive
    with pytest.raises(AttributeError, match=r"LIFCore.tau is read-only.*LIFParameters"):
        core.tau = 0.9
    with pytest.raises(dataclasses.FrozenInstanceError):
        core.params.tau = 0.9
    assert core.tau == 0.3


@pytest.mark.parametrize("kwargs, message", [
    ({"threshold": 0.0}, "threshold must be > 0"),
    ({"tau": 1.5}, r"tau must lie in \[0, 1\]"),
    ({"tau_min": 0.8, "tau_max": 0.2}, "must not exceed"),
    ({"beta": "5"}, "beta must be a number"),
])
def test_bad_neuron_constants_name_themselves(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        LIFParameters(**kwargs)


def test_core_takes_its_neuron_constants_as_one_object():
    with pytest.raises(TypeError, match="params must be a LIFParameters"):
        LIFCore([torch.nn.Linear(3, 4)], None, (3,), params={"tau": 0.5})


# ------------------------------------------------------------------ explicit backends
@pytest.mark.parametrize("kwargs, message", [
    ({"backend": "cuda"}, r"backend must be one of \('auto', 'reference', 'fused'\), got 'cuda'"),
    ({"synapse_backend": "sparse"}, r"synapse_backend must be one of \('auto', 'dense', 'event'\)"),
    ({"backend": "reference", "synapse_backend": "event"}, "backend='reference' runs every synapse"),
])
def test_bad_backend_choices_are_refused_at_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_model("osfd", (6,), 2, hidden_sizes=(8,), **kwargs)


def test_fused_backend_refuses_a_surrogate_without_kernel():
    with pytest.raises(ValueError, match="backend='fused' runs the ATan and sigmoid surrogates"):
        make_model("osfd", (6,), 2, hidden_sizes=(8,), backend="fused", surrogate=lambda x: (x > 0).float())


def test_fused_backend_is_refused_when_the_kernel_is_switched_off(monkeypatch):
    monkeypatch.setattr(B, "_FUSED", False)
    with pytest.raises(ValueError, match=r"needs the C\+\+ kernel, which is unavailable here: switched off"):
        make_model("osfd", (6,), 2, hidden_sizes=(8,), backend="fused")
    core = make_model("osfd", (6,), 2, hidden_sizes=(8,))
    assert "reference: the kernel is switched off" in repr(core)


@requires_kernel
def test_fused_backend_names_what_keeps_a_call_off_the_kernel():
    core = make_model("osfd", (6,), 2, hidden_sizes=(8,), backend="fused").double()
    with pytest.raises(RuntimeError, match=r"backend='fused'\) cannot run this call: the kernel takes float32 CPU"):
        core(_td(core, [3]).double())


@requires_kernel
@pytest.mark.parametrize("grad", [False, True], ids=["acting", "training"])
def test_reference_backend_never_calls_the_kernel_and_agrees_with_auto(grad, monkeypatch):
    torch.manual_seed(1)
    auto = make_model("osfd", (6,), 2, hidden_sizes=(16, 16))
    ref = make_model("osfd", (6,), 2, hidden_sizes=(16, 16), backend="reference")
    ref.load_state_dict(auto.state_dict())
    td = _td(auto, [5])
    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    with torch.set_grad_enabled(grad):
        out_ref = ref(td.clone())
        assert calls == []
        out_auto = auto(td.clone())
        assert calls and calls[0] == "stack_forward"
    torch.testing.assert_close(out_ref["action_value"], out_auto["action_value"], rtol=1e-5, atol=1e-5)


@requires_kernel
def test_synapse_backend_runs_the_mode_it_names(monkeypatch):
    """The acting step's spiking synapses run dense (bit-equal to nn.Linear) or event-driven as asked."""
    torch.manual_seed(2)
    modes = {}
    for mode in ("dense", "event"):
        core = make_model("qann", (6,), 3, hidden_sizes=(32, 32), synapse_backend=mode)
        modes[mode] = core
    modes["event"].load_state_dict(modes["dense"].state_dict())
    seen = []
    real = B.kernel().stack_forward
    monkeypatch.setattr(B, "_EXT", type("Ext", (), {"stack_forward": staticmethod(
        lambda *a: seen.append(a[-2]) or real(*a))})())
    td = _td(modes["dense"], [16])
    with torch.no_grad():
        modes["dense"](td.clone())
        modes["event"](td.clone())
    assert seen == [B.SYNAPSE_MODE["dense"], B.SYNAPSE_MODE["event"]]


@requires_kernel
def test_global_forward_hooks_send_the_step_to_the_layer_path(monkeypatch):
    """The one-call step cannot run module hooks: a global hook (torch's private registry) must see
    every synapse call. Fails loudly if torch moves that registry."""
    core = make_model("osfd", (6,), 2, hidden_sizes=(8, 8))
    seen = []
    handle = torch.nn.modules.module.register_module_forward_hook(lambda m, a, out: seen.append(type(m).__name__))
    try:
        with torch.no_grad():
            core(_td(core, [2]))
    finally:
        handle.remove()
    assert seen.count("Linear") == 3


def test_fast_tensordict_access_equals_the_public_get_and_set():
    """td_access uses tensordict's private _get_str/_set_str on the hot path; fails loudly if they change."""
    td = TensorDict({"a": torch.zeros(3, 2)}, [3])
    assert fast_get(td, "a") is td.get("a") and fast_get(td, "missing") is None
    fast_set(td, "b", torch.ones(3))
    fast_set(td, ("n", "c"), torch.ones(3, 1))
    assert torch.equal(td["b"], torch.ones(3)) and td["n", "c"].shape == (3, 1)
    assert B._is_wrapped is not None  # functorch's wrapper test (vmap detection) still exists


# ------------------------------------------------------------------ empty batches
@pytest.mark.parametrize("backend", ["auto", "reference"])
@pytest.mark.parametrize("grad", [False, True], ids=["acting", "training"])
@pytest.mark.parametrize("family, opts", SPIKING, ids=[f for f, _ in SPIKING])
def test_an_empty_batch_gives_empty_outputs(family, opts, grad, backend):
    core = make_model(family, (6,), 3, hidden_sizes=(8, 8), backend=backend, **opts)
    with torch.set_grad_enabled(grad):
        out = core(_td(core, [0]))
        assert out["action_value"].shape == (0, 3)
        for k in core.state_keys:
            assert out["next", k].shape == (0, *core._state_shapes[k])
        if core.state_keys:
            with set_recurrent_mode(True):
                seq = core(_td(core, [0, 4]))
            assert seq["action_value"].shape == (0, 4, 3)
        if grad:
            out["action_value"].sum().backward()


@requires_kernel
def test_kernel_entry_points_take_an_empty_batch():
    ext = B.kernel()
    c = torch.zeros(0, 2, 5)
    s, v, stats = ext.lif_forward(c, c, c, c, None, 2, *LIFParameters(adaptive=True).kernel_args, True)
    assert s.shape == v.shape == (0, 2, 5) and stats.shape == (0, 2, 4)
    for mode in (0, 1, 2):
        assert ext.synapse_forward(torch.zeros(0, 7), torch.randn(3, 7), None, mode, 1).shape == (0, 3)


# ------------------------------------------------------------------ the synapse cost model's rule
@requires_kernel
@pytest.mark.parametrize("threads", [1, 2])
def test_auto_synapse_runs_the_path_its_cost_model_names(threads):
    """Not a pinned decision: whatever the model's constants, auto mode runs exactly the path
    ``synapse_plan`` predicts (bit for bit its output), over batches, widths and firing rates."""
    ext, previous = B.kernel(), torch.get_num_threads()
    torch.manual_seed(4)
    chose = set()
    try:
        torch.set_num_threads(threads)
        for n, k, o in [(1, 64, 64), (8, 512, 512), (64, 512, 512), (64, 512, 4), (256, 128, 128)]:
            lin = torch.nn.Linear(k, o)
            for rate in (0.02, 0.2, 0.45, 0.9):
                x = (torch.rand(n, k) < rate).float()
                _, _, event = B.synapse_plan(n, k, o, int(x.count_nonzero()), True, threads)
                with torch.no_grad():
                    got = ext.synapse_forward(x, lin.weight, lin.bias, 0, 1)
                    want = ext.synapse_forward(x, lin.weight, lin.bias, 1 if event else 2, 1)
                assert torch.equal(got, want), (n, k, o, rate, event)
                chose.add(event)
    finally:
        torch.set_num_threads(previous)
    assert chose == {True, False}  # the grid crosses over: both paths were checked


@requires_kernel
def test_synapse_costs_can_be_refit_and_bad_names_change_nothing():
    before = B.synapse_costs()
    try:
        B.set_synapse_costs(dense_call=1e12)  # dense made hopeless: event-driven everywhere it may run
        assert B.synapse_plan(64, 512, 512, 64 * 512, True, 1)[2]
        B.set_synapse_costs(dense_call=before["dense_call"], transpose=1e9)
        assert not B.synapse_plan(64, 512, 512, 10, True, 1)[2]
        assert not B.synapse_plan(4, 512, 512, 10, True, 1)[2]  # below min_batch: always dense
        with pytest.raises(ValueError, match="unknown synapse cost"):
            B.set_synapse_costs(transpose=0.1, warp=9.0)
        assert B.synapse_costs()["transpose"] == 1e9
    finally:
        B.set_synapse_costs(**before)
    assert B.synapse_costs() == before


# ------------------------------------------------------------------ the kernel's build
def test_kernel_cache_name_follows_sources_torch_and_flags(monkeypatch):
    name = B.build_name()
    assert name.startswith("osfd_lif_kernel_") and name == B.build_name()
    monkeypatch.setattr(B, "_CFLAGS", ("-O2",))
    assert B.build_name() != name
    monkeypatch.undo()
    monkeypatch.setattr(torch, "__version__", "0.0.0")
    assert B.build_name() != name


def test_two_checkouts_of_the_same_sources_build_apart(monkeypatch, tmp_path):
    # ninja names sources by absolute path: sharing one build dir, two checkouts rebuilt each other's
    # kernel at every process start (seen with a git worktree beside a running study)
    name = B.build_name()
    copy = tmp_path / "other_checkout" / "csrc"
    shutil.copytree(B._CSRC, copy)
    monkeypatch.setattr(B, "_CSRC", copy)
    other = B.build_name()
    assert other != name and other.startswith("osfd_lif_kernel_") and other == B.build_name()


_LOAD = ("import warnings; warnings.simplefilter('always')\n"
         "from osfd_torchrl.spiking import backend as B\n"
         "ext = B.kernel(); print('loaded' if ext is not None else 'fallback', B.unavailable_reason())\n")


def _python(code: str, env: dict | None = None, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "OSFD_FUSED": "1", **(env or {})})


@requires_kernel
def test_a_stale_build_lock_is_removed_and_the_kernel_loads():
    """torch's loader waits forever on a ``lock`` file a killed builder left; ours removes it and says so."""
    B.kernel()  # built here already: the child only loads
    baton = B.build_directory() / "lock"
    baton.touch()
    try:
        run = _python(_LOAD, timeout=120)
    finally:
        baton.unlink(missing_ok=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("loaded") and "removed a stale build lock" in run.stderr


def test_missing_ninja_gives_one_clear_fallback_warning(tmp_path):
    code = ("import sys; sys.modules['ninja'] = None\n" + _LOAD +
            "from osfd_torchrl import make_model\n"
            "core = make_model('osfd', (4,), 2, hidden_sizes=(8,))\n"
            "assert 'reference: the kernel is it did not build' in repr(core)\n"
            "try:\n    make_model('osfd', (4,), 2, hidden_sizes=(8,), backend='fused')\n"
            "except ValueError as e:\n    print('refused:', e)\n")
    run = _python(code, env={"PATH": str(tmp_path), "TORCH_EXTENSIONS_DIR": str(tmp_path / "ext")})
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("fallback") and "refused: backend='fused' needs the C++ kernel" in run.stdout
    assert run.stderr.count("fused LIF kernel unavailable") == 1 and "Ninja is required" in run.stderr


def test_missing_compiler_gives_one_clear_fallback_warning(tmp_path):
    run = _python(_LOAD, env={"CXX": str(tmp_path / "no-such-c++"), "TORCH_EXTENSIONS_DIR": str(tmp_path)})
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("fallback") and run.stderr.count("fused LIF kernel unavailable") == 1


@pytest.mark.slow
@requires_kernel
def test_a_build_killed_midway_does_not_hang_the_next_run(tmp_path):
    """SIGKILL a first build once torch has taken its build lock; the next process builds and loads."""
    env = {**os.environ, "TORCH_EXTENSIONS_DIR": str(tmp_path)}
    first = subprocess.Popen([sys.executable, "-c", _LOAD], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not any(Path(tmp_path).glob("osfd_lif_kernel_*/lock")) and time.time() < deadline:
        time.sleep(0.05)
    assert first.poll() is None, "the first build ended before it could be killed"
    first.send_signal(signal.SIGKILL)
    first.wait()
    assert any(Path(tmp_path).glob("osfd_lif_kernel_*/lock"))  # the dead builder's baton is left behind
    second = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert second.stdout.startswith("loaded") and "removed a stale build lock" in second.stderr
