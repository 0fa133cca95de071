"""The fused C++ layer step equals the reference composition, forward and backward."""

import contextlib

import pytest
import torch
from helpers import KernelSpy as _Spy
from helpers import requires_kernel

from osfd_torchrl.spiking import ATan, LIFParameters, Sigmoid
from osfd_torchrl.spiking import backend as B
from osfd_torchrl.spiking import layer as L
from osfd_torchrl.spiking import stack as S

pytestmark = requires_kernel

CASES = [
    # name, feature shape, feature_dims, cfg
    ("fixed", (12,), 1, LIFParameters(tau=0.5)),
    ("adaptive", (12,), 1, LIFParameters(adaptive=True, psi="current_bias")),
    ("adaptive-detach", (12,), 1, LIFParameters(adaptive=True, psi="current_bias", detach_reset=True, beta=3.0)),
    ("per-neuron", (12,), 0, LIFParameters(adaptive=True, psi="current_bias")),
    ("conv-layer", (3, 4, 4), 3, LIFParameters(adaptive=True, psi="current_bias", threshold=0.7)),
    ("conv-channel", (3, 4, 4), 2, LIFParameters(adaptive=True, psi="current_bias", tau_min=0.2, tau_max=0.6)),
    ("centred", (12,), 1, LIFParameters(adaptive=True, psi="current_bias", cos_center=0.6, beta=9.0)),
    # the other readings: tau from a detached feature (here the current itself), no gradient through it
    ("detached-feature", (12,), 1, LIFParameters(adaptive=True, psi="synaptic", cos_center=-0.3)),
    ("detached-conv", (3, 4, 4), 2, LIFParameters(adaptive=True, psi="input", beta=20.0, cos_center=0.9)),
]


def test_the_extension_builds_here():
    assert B.unavailable_reason() is None and B.kernel() is not None


def _inputs(shape, with_v=True, with_psi=True, with_keep=True, grad=True):
    n = 5
    c = (torch.randn(n, *shape) * 1.5).requires_grad_(grad)
    v = (torch.randn(n, *shape)).requires_grad_(grad) if with_v else None
    psi = torch.randn(n, *shape).requires_grad_(grad) if with_psi else None
    if psi is not None:
        with torch.no_grad():
            psi[1].zero_()  # a zero feature: cos = 0, gradients finite
    init = torch.tensor([False, True, False, False, True]) if with_keep else None
    return c, v, psi, init


def _run(fused, c, v, psi, init, cfg, sur, fdims, monkeypatch):
    monkeypatch.setattr(B, "_FUSED", fused)
    assert B.can_fuse(c) == fused
    return L.layer_step(c, v, psi, init, cfg, sur, fdims)


@pytest.mark.parametrize("sur", [ATan(2.0), Sigmoid(4.0)], ids=["atan", "sigmoid"])
@pytest.mark.parametrize("name, shape, fdims, cfg", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("parts", [(True, True, True), (True, True, False), (False, False, True), (True, False, True)],
                         ids=["all", "no-keep", "fresh", "no-psi"])
def test_forward_and_backward_match_the_reference(name, shape, fdims, cfg, sur, parts, monkeypatch):
    torch.manual_seed(3)
    with_v, with_psi, with_keep = parts
    c, v, psi, keep = _inputs(shape, with_v, with_psi and cfg.adaptive, with_keep)
    grads_s, grads_v = torch.randn(5, *shape), torch.randn(5, *shape)
    results = []
    for fused in (True, False):
        leaves = [t for t in (c, v, psi) if t is not None]
        for t in leaves:
            t.grad = None
        s, v_next = _run(fused, c, v, psi, keep, cfg, sur, fdims, monkeypatch)
        ((s * grads_s).sum() + (v_next * grads_v).sum()).backward()
        results.append((s.detach(), v_next.detach(), [None if t.grad is None else t.grad.clone() for t in leaves]))
    (s_f, v_f, g_f), (s_r, v_r, g_r) = results
    torch.testing.assert_close(s_f, s_r)
    torch.testing.assert_close(v_f, v_r, atol=1e-5, rtol=1e-5)
    for a, b in zip(g_f, g_r):
        if a is None or b is None:  # the previous feature of a detached reading: no gradient on either path
            assert a is None and b is None and not cfg.psi_has_grad
            continue
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)


def test_acting_without_grad_matches_the_reference(monkeypatch):
    c, v, psi, keep = _inputs((64,), grad=False)
    cfg = LIFParameters(adaptive=True)
    with torch.no_grad():
        s_f, v_f = _run(True, c, v, psi, keep, cfg, ATan(), 1, monkeypatch)
        s_r, v_r = _run(False, c, v, psi, keep, cfg, ATan(), 1, monkeypatch)
    torch.testing.assert_close(s_f, s_r)
    torch.testing.assert_close(v_f, v_r, atol=1e-5, rtol=1e-5)


def test_non_contiguous_inputs_are_read_correctly(monkeypatch):
    c, v, psi, _ = _inputs((8,), grad=False)
    big_v = torch.randn(5, 3, 8)
    big_v[:, 1] = v
    cfg = LIFParameters(adaptive=True)
    fused = _run(True, c, big_v[:, 1], psi, None, cfg, ATan(), 1, monkeypatch)
    ref = _run(False, c, v, psi, None, cfg, ATan(), 1, monkeypatch)
    torch.testing.assert_close(fused[1], ref[1], atol=1e-5, rtol=1e-5)


def test_vmap_and_custom_surrogates_use_the_reference(monkeypatch):
    monkeypatch.setattr(B, "_FUSED", True)
    c, v, psi, _ = _inputs((8,), grad=False)
    cfg = LIFParameters(adaptive=True)
    out = torch.vmap(lambda ci, vi, pi: L.layer_step(ci[None], vi[None], pi[None], None, cfg, ATan(), 1)[1])(c, v, psi)
    ref = L.reference_layer_step(c, v, psi, None, cfg, ATan(), 1)[1]
    torch.testing.assert_close(out.squeeze(1), ref)
    assert B.surrogate_kind(lambda x: (x > 0).float()) is None
    with torch.no_grad():
        assert not B.can_fuse(torch.zeros(3, dtype=torch.float64))


STACK_FAMILIES = [("qann", {}), ("snn", {"time_steps": 3}), ("osfd_fixed", {"tau": 0.7}), ("osfd", {}),
                  ("osfd", {"tau_per_channel": True}), ("osfd", {"beta": 2.0, "threshold": 0.6}),
                  ("osfd", {"psi": "current_bias"}), ("osfd", {"psi": "input", "cos_center": 0.5}),
                  ("osfd", {"psi": "current_bias", "tau_per_channel": True, "cos_center": -0.2})]


def _lively_core(family, opts, seed, hidden=(24, 16)):
    """A seeded model on 10 inputs, 3 outputs, with weights scaled up for realistic firing."""
    from osfd_torchrl import make_model

    torch.manual_seed(seed)
    core = make_model(family, (10,), 3, hidden_sizes=hidden, **opts)
    with torch.no_grad():
        for name, p in core.named_parameters():
            if name.endswith("weight"):
                p.mul_(3.0)
    return core


def _stack_case(family, opts, batch=6):
    from tensordict import TensorDict

    core = _lively_core(family, opts, 5)
    td = TensorDict({"observation": torch.randn(batch, 10),
                     "is_init": torch.tensor([True, False, False, True, False, False])[:batch, None]}, [batch])
    for k in core.state_keys:
        td[k] = torch.randn(batch, *core._state_shapes[k])
    return core, td


def _ids(cases) -> list[str]:
    return [f"{f}-{'-'.join(f'{k}={v}' for k, v in o.items()) or 'default'}" for f, o in cases]


STACK_IDS = _ids(STACK_FAMILIES)


@pytest.mark.parametrize("family, opts", STACK_FAMILIES, ids=STACK_IDS)
def test_acting_step_in_one_call_equals_the_layer_by_layer_step(family, opts, monkeypatch):
    """Without autograd the core's step runs as one C++ call; same outputs and next states, bit for bit."""
    core, td = _stack_case(family, opts)
    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    with torch.no_grad():
        one_call = core(td.clone())
    assert calls == ["stack_forward"]
    calls.clear()
    with _layer_by_layer(core):
        layered = core(td.clone())
    assert "stack_forward" not in calls and "lif_forward" in calls
    for key in [core.out_key, *[("next", k) for k in core.state_keys]]:
        torch.testing.assert_close(one_call[key], layered[key].detach(), rtol=0, atol=0)
    monkeypatch.setattr(B, "_FUSED", False)
    reference = core(td.clone())
    for key in [core.out_key, *[("next", k) for k in core.state_keys]]:
        torch.testing.assert_close(one_call[key], reference[key].detach(), rtol=1e-5, atol=1e-5)


def test_forward_hooks_on_synapses_still_fire_when_acting(monkeypatch):
    """A hook (EnergyMeter, diagnostics) sees every synapse call: the one-call step steps aside."""
    core, td = _stack_case("osfd", {})
    calls, seen = [], []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    handle = core.synapses[1].register_forward_hook(lambda m, a, out: seen.append(out.shape))
    with torch.no_grad():
        core(td)
    handle.remove()
    assert seen == [torch.Size([6, 16])] and "stack_forward" not in calls
    with torch.no_grad():
        core(td)
    assert "stack_forward" in calls


@contextlib.contextmanager
def _layer_by_layer(core):
    """Run ``core`` layer by layer (nn.Linear, one kernel call per LIF layer) instead of in one call."""
    object.__setattr__(core, "_one_call", False)
    try:
        yield core
    finally:
        object.__setattr__(core, "_one_call", True)




# ------------------------------------------------------------------ event-driven synapses
AUTO, EVENT, DENSE = 0, 1, 2  # synapse_forward modes
UNKNOWN = -1  # binary: let the kernel look


@pytest.mark.parametrize("n, k, o", [(1, 16, 16), (3, 37, 5), (7, 20, 17), (8, 512, 512), (64, 100, 33), (64, 48, 4)])
@pytest.mark.parametrize("graded", [False, True], ids=["spikes", "graded"])
@pytest.mark.parametrize("bias", [True, False], ids=["bias", "no-bias"])
def test_event_driven_synapse_equals_the_dense_linear(n, k, o, graded, bias):
    """Summing the weight columns of the active inputs is x W^T + b up to float rounding, for any
    width (tails of 16-wide tiles), all-silent rows and graded inputs (the spike average of T > 1)."""
    torch.manual_seed(11)
    lin = torch.nn.Linear(k, o, bias=bias)
    x = (torch.rand(n, k) < 0.3).float()
    x[0] = 0.0  # a silent sample
    if graded:
        x = x * torch.randint(1, 4, (n, k)).float() / 3
    ext = B.kernel()
    with torch.no_grad():
        want = lin(x)
        for binary in (UNKNOWN, 0 if graded else 1):
            got = ext.synapse_forward(x, lin.weight, lin.bias, EVENT, binary)
            torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
        assert torch.equal(ext.synapse_forward(x, lin.weight, lin.bias, DENSE, UNKNOWN), want)


# the cost model fitted on the AVX-512 development machine (csrc/synapse.cpp's Costs defaults): the
# choice tests below check the model's logic under known constants, not this machine's speed
AVX512_COSTS = dict(dense_call=5000, dense_input=0.4, dense_mac=0.014, dense_weight=0.08, transpose=0.1,
                    compact=0.17, sample_tile=3.6, add=0.34, add_l2=0.42)


@pytest.fixture
def avx512_costs():
    before = B.set_synapse_costs(**AVX512_COSTS)
    yield
    B.set_synapse_costs(**before)


def test_shipped_costs_follow_the_vector_width_the_kernel_runs_with():
    """AVX2-only CPUs ship their own fit (event-driven adds ~15x dearer than with AVX-512)."""
    import os

    flags = open("/proc/cpuinfo").read().split() if os.path.exists("/proc/cpuinfo") else []
    costs = B.synapse_costs()
    if "avx512f" in flags:
        assert costs["add"] == AVX512_COSTS["add"]
    elif "avx2" in flags:
        assert costs["add"] > 10 * AVX512_COSTS["add"] and costs["dense_mac"] > AVX512_COSTS["dense_mac"]


def test_synapse_runs_dense_on_dense_input_and_event_driven_on_sparse_spikes(avx512_costs):
    torch.manual_seed(12)
    lin = torch.nn.Linear(512, 512)
    ext = B.kernel()
    with torch.no_grad():
        dense_input = torch.randn(64, 512)
        assert torch.equal(ext.synapse_forward(dense_input, lin.weight, lin.bias, AUTO, UNKNOWN), lin(dense_input))
        spikes = (torch.rand(64, 512) < 0.1).float()
        event = ext.synapse_forward(spikes, lin.weight, lin.bias, EVENT, 1)
        assert torch.equal(ext.synapse_forward(spikes, lin.weight, lin.bias, AUTO, 1), event)
        one = spikes[:1]  # batch 1: the transpose would cost more than the dense product
        assert torch.equal(ext.synapse_forward(one, lin.weight, lin.bias, AUTO, 1), lin(one))


def test_synapse_credits_the_dense_product_its_intra_op_threads(avx512_costs):
    """45% firing at batch 64: event-driven on one thread, dense (multi-threaded at::linear) on two."""
    torch.manual_seed(17)
    lin = torch.nn.Linear(512, 512)
    ext = B.kernel()
    spikes = (torch.rand(64, 512) < 0.45).float()
    threads = torch.get_num_threads()
    try:
        with torch.no_grad():
            torch.set_num_threads(1)
            assert torch.equal(ext.synapse_forward(spikes, lin.weight, lin.bias, AUTO, 1),
                               ext.synapse_forward(spikes, lin.weight, lin.bias, EVENT, 1))
            torch.set_num_threads(2)
            assert torch.equal(ext.synapse_forward(spikes, lin.weight, lin.bias, AUTO, 1), lin(spikes))
    finally:
        torch.set_num_threads(threads)


@pytest.mark.parametrize("family, opts", [("qann", {}), ("osfd", {}), ("snn", {"time_steps": 3})],
                         ids=["qann", "osfd", "snn-T3"])
def test_acting_step_with_event_synapses_matches_the_dense_step(family, opts):
    """Batch 64, widths 256 and ~30% firing: the one-call step sums active weights. Output, next
    membranes and currents equal the all-dense step within float rounding; with events off, bit for
    bit the layer-by-layer nn.Linear path."""
    core = _lively_core(family, opts, 13, hidden=(256, 256))
    x, init = torch.randn(64, 10), torch.rand(64) < 0.2
    v = [torch.randn(64, 256) if core.state_keys else None for _ in range(2)]
    psi = [torch.randn(64, 256) if core.adaptive else None for _ in range(2)]

    def step(mode):
        out, v_next, currents = S.fused_stack_step(x, core._stack_synapses, core.readout, v, psi,
                                                   init if core.state_keys else None, core._groups,
                                                   core._geometry, core.time_steps, core.params,
                                                   B.SYNAPSE_MODE[mode])
        return [out, *v_next, *currents]

    with torch.no_grad():
        events, dense = step("event"), step("dense")
    with _layer_by_layer(core):
        layered = core._decide(x, v, psi, init if core.state_keys else None)
    assert not torch.equal(events[-1], dense[-1])  # the second synapse's current: the event-driven sum ran
    for e, d in zip(events, dense):
        torch.testing.assert_close(e, d, rtol=1e-5, atol=1e-5)
    flat = [layered[0], *layered[1], *layered[2]]
    for d, ref in zip(dense, flat):
        torch.testing.assert_close(d, ref.detach(), rtol=0, atol=0)


# ------------------------------------------------------------------ one-node training step
def _assert_one_node_equals_layer_by_layer(core, td, recurrent: bool, monkeypatch, grad_atol: float) -> None:
    """With autograd ``core``'s step runs as one node (C++ forward and backward): outputs and next states
    bit-equal, and the gradients of every weight, bias, input and carried state close, to the per-layer
    autograd path."""
    from torchrl.modules import set_recurrent_mode

    inputs = [td["observation"], *[td[k] for k in core.state_keys]]

    def run(one_node: bool):
        core.zero_grad()
        with contextlib.nullcontext() if one_node else _layer_by_layer(core), set_recurrent_mode(recurrent):
            out = core(td.clone(False))
        nexts = [out["next", k] for k in core.state_keys]
        loss = (out[core.out_key] ** 2).sum() + sum((t * torch.linspace(-1, 1, t.shape[-1])).sum() for t in nexts
                                                     if t.requires_grad)
        grads = torch.autograd.grad(loss, [*core.parameters(), *inputs], allow_unused=True)
        return [out[core.out_key].detach(), *[t.detach() for t in nexts]], grads

    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    fused_out, fused_grads = run(True)
    assert "stack_forward" in calls and "stack_backward" in calls and "lif_forward" not in calls
    calls.clear()
    layered_out, layered_grads = run(False)
    assert "stack_forward" not in calls and "lif_forward" in calls
    for a, b in zip(fused_out, layered_out):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    for a, b in zip(fused_grads, layered_grads):
        if b is None:
            assert a is None or not a.any()
        else:
            torch.testing.assert_close(a, b, rtol=1e-5, atol=grad_atol)


TRAIN_FAMILIES = [("qann", {}), ("osfd_fixed", {"tau": 0.7}), ("osfd", {}), ("osfd", {"tau_per_channel": True}),
                  ("osfd", {"beta": 2.0, "threshold": 0.6, "surrogate": "sigmoid"}), ("osfd", {"detach_reset": True}),
                  ("osfd", {"psi": "current_bias"}), ("osfd", {"psi": "current_bias", "cos_center": 0.4}),
                  ("osfd", {"psi": "input", "beta": 20.0, "cos_center": 0.9})]


@pytest.mark.parametrize("family, opts", TRAIN_FAMILIES,
                         ids=_ids(TRAIN_FAMILIES))
@pytest.mark.parametrize("layout", ["step", "sequence-T1", "sequence-T3"])
def test_training_step_in_one_node_equals_the_layer_by_layer_autograd(family, opts, layout, monkeypatch):
    """With autograd the core's step is one node (C++ forward and backward); outputs, next states and
    the gradients of every weight, bias, input and carried state equal the per-layer autograd path."""
    from tensordict import TensorDict

    core = _lively_core(family, opts, 14)
    batch = [6] if layout == "step" else [2, 1] if layout == "sequence-T1" else [2, 3]
    td = TensorDict({"observation": torch.randn(*batch, 10).requires_grad_(),
                     "is_init": torch.rand(*batch, 1) < 0.3}, batch)
    for k in core.state_keys:
        td[k] = torch.randn(*batch, *core._state_shapes[k]).requires_grad_()
    _assert_one_node_equals_layer_by_layer(core, td, layout != "step", monkeypatch, grad_atol=1e-6)


@pytest.mark.parametrize("grad", [False, True], ids=["acting", "training"])
@pytest.mark.parametrize("as_params", [False, True], ids=["tensors", "parameters"])
def test_one_call_steps_use_the_weights_a_functional_call_swaps_in(grad, as_params):
    """DQNLoss runs the target network by swapping parameters in (TensorDictParams.to_module): the
    one-call steps read those, not the module's own."""
    from tensordict import TensorDict
    from tensordict.nn import TensorDictParams

    from osfd_torchrl import make_model

    torch.manual_seed(15)
    core = make_model("osfd", (10,), 3, hidden_sizes=(24, 16))
    other = TensorDict.from_module(core).apply(torch.randn_like)
    if as_params:
        other = TensorDictParams(other)
    td = TensorDict({"observation": torch.randn(4, 10), "is_init": torch.zeros(4, 1, dtype=torch.bool)}, [4])
    for k in core.state_keys:
        td[k] = torch.randn(4, *core._state_shapes[k])
    own = core(td.clone())["action_value"]
    with torch.set_grad_enabled(grad), other.to_module(core):
        one_call = core(td.clone())["action_value"]
        with _layer_by_layer(core):
            layered = core(td.clone())["action_value"]
    torch.testing.assert_close(one_call, layered, rtol=0, atol=0)
    assert not torch.allclose(one_call, own)


def test_a_core_without_read_out_trains_in_one_node_like_layer_by_layer(monkeypatch):
    """``readout=None``: the output is the last layer's spikes; gradients still match."""
    from tensordict import TensorDict

    from osfd_torchrl.modules import LIFCore

    torch.manual_seed(16)
    syn = [torch.nn.Linear(6, 12), torch.nn.Linear(12, 8, bias=False)]
    core = LIFCore(syn, None, (6,), params=LIFParameters(adaptive=True))
    td = TensorDict({"observation": torch.randn(5, 6), "is_init": torch.rand(5, 1) < 0.3}, [5])
    for k in core.state_keys:
        td[k] = torch.randn(5, *core._state_shapes[k])
    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    grads = []
    for one_node in (True, False):
        core.zero_grad()
        with contextlib.nullcontext() if one_node else _layer_by_layer(core):
            out = core(td.clone())
        (out[core.out_key] * torch.arange(8.0)).sum().backward()
        grads.append([p.grad.clone() for p in core.parameters()])
    assert "stack_backward" in calls
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("family", ["qann", "osfd"])
def test_a_grid_observation_flattened_by_the_first_synapse_takes_the_one_call_paths(family, monkeypatch):
    """The maze's [C, H, W] window through an mlp backbone: Sequential(Flatten, Linear) first. Acting
    and training run as one call / one node, equal to the layer-by-layer path."""
    from tensordict import TensorDict
    from torchrl.modules import set_recurrent_mode

    from osfd_torchrl import make_model

    torch.manual_seed(18)
    core = make_model(family, (6, 3, 3), 4, hidden_sizes=(32, 16))
    assert core._one_call and core._flatten_input
    td = TensorDict({"observation": torch.randn(5, 1, 6, 3, 3), "is_init": torch.rand(5, 1, 1) < 0.3}, [5, 1])
    for k in core.state_keys:
        td[k] = torch.randn(5, 1, *core._state_shapes[k])
    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    with torch.no_grad():
        acting = core(td[:, 0].clone())
    assert calls == ["stack_forward"]
    grads = []
    for one_node in (True, False):
        calls.clear()
        core.zero_grad()
        with contextlib.nullcontext() if one_node else _layer_by_layer(core), set_recurrent_mode(True):
            out = core(td.clone())
        (out["action_value"] ** 2).sum().backward()
        assert ("stack_backward" in calls) == one_node
        grads.append([out["action_value"].detach(), *[p.grad.clone() for p in core.parameters()]])
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    with _layer_by_layer(core), torch.no_grad():
        layered = core(td[:, 0].clone())
    torch.testing.assert_close(acting["action_value"], layered["action_value"], rtol=0, atol=0)


# ------------------------------------------------------------------ conv synapses (grid / image backbones)
CONV_CASES = [("grid", (6, 3, 3), "qann", {}), ("grid", (6, 3, 3), "osfd_fixed", {"tau": 0.7}),
              ("grid", (6, 3, 3), "osfd", {}), ("grid", (6, 3, 3), "osfd", {"tau_per_channel": True}),
              ("grid", (6, 3, 3), "osfd", {"psi": "current_bias"}), ("grid", (6, 3, 3), "osfd", {"psi": "input"}),
              ("grid", (6, 3, 3), "osfd", {"psi": "current_bias", "tau_per_channel": True}),
              ("grid", (6, 3, 3), "snn", {"time_steps": 3}), ("image", (2, 36, 36), "osfd", {})]


def _conv_case(backbone, shape, family, opts, batch):
    from tensordict import TensorDict

    from osfd_torchrl import make_model

    torch.manual_seed(21)
    core = make_model(family, shape, 4, backbone=backbone, hidden_sizes=(48,), **opts)
    with torch.no_grad():
        for name, p in core.named_parameters():
            if name.endswith("weight"):
                p.mul_(3.0)
    td = TensorDict({"observation": (torch.rand(*batch, *shape) < 0.4).float().requires_grad_(),
                     "is_init": torch.rand(*batch, 1) < 0.3}, batch)
    for k in core.state_keys:
        td[k] = torch.randn(*batch, *core._state_shapes[k]).requires_grad_()
    return core, td


@pytest.mark.parametrize("backbone, shape, family, opts", CONV_CASES,
                         ids=[f"{b}-{f}-{'-'.join(f'{k}={v}' for k, v in o.items()) or 'default'}"
                              for b, _, f, o in CONV_CASES])
def test_conv_cores_act_in_one_call_equal_to_the_layer_by_layer_step(backbone, shape, family, opts, monkeypatch):
    """The paper's grid net (Conv 3x3/32 pad 1 -> Conv 2x2/64 -> FC) and the strided image net act in one
    C++ call: outputs and next states bit-equal to nn.Conv2d + one kernel call per layer."""
    core, td = _conv_case(backbone, shape, family, opts, [7])
    assert core._one_call and not core._flatten_input
    calls = []
    monkeypatch.setattr(B, "_EXT", _Spy(B.kernel(), calls))
    with torch.no_grad():
        one_call = core(td.clone())
        assert calls == ["stack_forward"]
        calls.clear()
        with _layer_by_layer(core):
            layered = core(td.clone())
    assert "stack_forward" not in calls and "lif_forward" in calls
    for key in [core.out_key, *[("next", k) for k in core.state_keys]]:
        torch.testing.assert_close(one_call[key], layered[key], rtol=0, atol=0)
    assert one_call[core.out_key].abs().sum() > 0


@pytest.mark.parametrize("backbone, shape, family, opts", [c for c in CONV_CASES if c[2] != "snn"],
                         ids=[f"{b}-{f}-{'-'.join(f'{k}={v}' for k, v in o.items()) or 'default'}"
                              for b, _, f, o in CONV_CASES if f != "snn"])
@pytest.mark.parametrize("layout", ["step", "sequence-T1", "sequence-T3"])
def test_conv_cores_train_in_one_node_equal_to_the_layer_by_layer_autograd(backbone, shape, family, opts, layout,
                                                                          monkeypatch):
    """With autograd a conv core's step is one node (at::conv2d forward, convolution_backward in C++):
    outputs, next states and the gradients of every weight, bias, input and carried state equal the
    per-layer autograd path."""

    batch = [5] if layout == "step" else [2, 1] if layout == "sequence-T1" else [2, 3]
    core, td = _conv_case(backbone, shape, family, opts, batch)
    _assert_one_node_equals_layer_by_layer(core, td, layout != "step", monkeypatch, grad_atol=1e-5)


def test_synapses_the_kernel_cannot_run_keep_the_layer_path():
    """A dilated or grouped conv, a Linear over the last of several dims: per-layer path, same results."""
    from osfd_torchrl.modules import LIFCore

    dilated = LIFCore([torch.nn.Conv2d(2, 4, 3, dilation=2)], None, (2, 7, 7))
    grouped = LIFCore([torch.nn.Conv2d(2, 4, 3, groups=2)], None, (2, 7, 7))
    last_dim = LIFCore([torch.nn.Linear(5, 3)], None, (4, 5))
    conv_readout = LIFCore([torch.nn.Conv2d(2, 4, 3)], torch.nn.Linear(5, 2), (2, 7, 7))
    plain = LIFCore([torch.nn.Conv2d(2, 4, 3, stride=2, padding=1), torch.nn.Sequential(torch.nn.Flatten(1),
                    torch.nn.Linear(64, 8))], torch.nn.Linear(8, 2), (2, 7, 7))
    assert [c._one_call for c in (dilated, grouped, last_dim, conv_readout, plain)] == [False, False, False, False,
                                                                                           True]
