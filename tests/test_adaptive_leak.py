"""The adaptive leak as the paper describes it (eq. 15, section 5): tau drops at an abrupt change of the
input and stays high while the input is static, for the library's default reading of psi; the readings
of psi as named choices; the legacy reading as the earlier editions ran it."""

import pytest
import torch
from omegaconf import OmegaConf
from torch import nn

from osfd_torchrl import make_model
from osfd_torchrl.envs import make_env
from osfd_torchrl.modules import LIFCore
from osfd_torchrl.modules.diagnostics import trajectory_activity
from osfd_torchrl.spiking import LIFParameters
from osfd_torchrl.spiking.lif import LEGACY_PSI, PSI_READINGS, safe_cosine
from osfd_torchrl.training.legacy import upgrade_run_config

LEGACY = {"psi": "current_bias", "cos_center": 0.0, "beta": 5.0}  # editions 1-2
HOLD = 8  # steps each side of the change


def _held(before: torch.Tensor, after: torch.Tensor) -> torch.Tensor:
    """An episode that sees ``before`` for HOLD steps, then ``after`` for HOLD steps: ``[2 * HOLD, *obs]``."""
    return torch.cat([before.expand(HOLD, *before.shape), after.expand(HOLD, *after.shape)])


def _first_layer_tau(core: LIFCore, episode: torch.Tensor) -> torch.Tensor:
    return trajectory_activity(core, episode)[0]["tau"]


def adapts(tau: torch.Tensor, high: float = 0.8, drop: float = 0.3) -> bool:
    """The paper's sentence on one held episode: tau high on every static step (after the first, which
    starts fresh) and at least ``drop`` lower at the change than on the static step before it."""
    static = torch.cat([tau[1:HOLD], tau[HOLD + 1:]])
    return bool((static >= high).all() and tau[HOLD] <= tau[HOLD - 1] - drop)


def _grid_core(obs_shape, n_actions, seed=1, **leak) -> LIFCore:
    torch.manual_seed(seed)
    return make_model("osfd", obs_shape, n_actions, backbone="grid", **leak)


def _rollout(name: str, steps: int, **kw) -> tuple[torch.Tensor, torch.Tensor]:
    env = make_env(name, num_envs=1, seed=0, **kw)
    torch.manual_seed(0)
    td = env.rollout(steps, break_when_any_done=False)
    obs = td["observation"].reshape(steps, *td["observation"].shape[-3:])
    return obs, td["is_init"].reshape(-1)


def _abrupt(obs: torch.Tensor, candidates: list[int]) -> int:
    """The first candidate step whose observation is far from the previous one (raw cosine < 0.6)."""
    for t in candidates:
        if safe_cosine(obs[t - 1:t], obs[t:t + 1], 3).item() < 0.6:
            return t
    raise AssertionError("no abrupt change among the candidates")


@pytest.fixture(scope="module")
def maze_change():
    obs, _ = _rollout("maze:s_shape", 300, radius=1)
    crossings = [t for t in range(1, len(obs)) if (obs[t, 0] != obs[t - 1, 0]).any()]  # the wall channel moves
    t = _abrupt(obs, crossings)
    return _held(obs[t - 1], obs[t]), obs.shape[1:]


@pytest.fixture(scope="module")
def pacman_change():
    obs, init = _rollout("pacman:mediumClassic", 1000, radius=1)
    ghost = obs[:, 3].flatten(1).sum(1)
    enters = [t for t in range(1, len(obs)) if ghost[t - 1] == 0 and ghost[t] > 0 and not init[t]]
    t = _abrupt(obs, enters)
    return _held(obs[t - 1], obs[t]), obs.shape[1:]


def test_tau_drops_at_a_step_input_and_stays_high_while_it_is_static():
    """One linear layer, a binary input whose active set changes by 70% at the step."""
    torch.manual_seed(0)
    x1 = torch.zeros(100)
    x1[:20] = 1
    x2 = torch.zeros(100)
    x2[14:34] = 1  # 6 of 20 inputs shared: the currents' cosine ~0.3
    episode = _held(x1, x2)
    for leak, expected in (({}, True), (LEGACY, False)):
        torch.manual_seed(3)
        core = make_model("osfd", (100,), 4, hidden_sizes=(64,), **leak)
        assert adapts(_first_layer_tau(core, episode)) is expected, leak


@pytest.mark.parametrize("change", ["maze_change", "pacman_change"])
def test_tau_drops_when_the_window_changes_and_not_while_it_holds(change, request):
    """A recorded maze window as the ball crosses into a new cell, a recorded Pac-Man window as a ghost
    enters it: the default reading adapts, the editions' reading (bias included, uncentred) does not."""
    episode, shape = request.getfixturevalue(change)
    n_actions = 4 if change == "maze_change" else 5
    tau_default = _first_layer_tau(_grid_core(shape, n_actions), episode)
    tau_legacy = _first_layer_tau(_grid_core(shape, n_actions, **LEGACY), episode)
    assert adapts(tau_default), tau_default
    assert not adapts(tau_legacy), tau_legacy
    assert tau_legacy[HOLD - 1] - tau_legacy[HOLD] < 0.15  # the editions' leak barely moved: ~fixed at 0.89


def test_a_small_change_lowers_the_default_tau_only_a_little():
    """The default leak is graded, not a change detector: a ghost entering while Pac-Man stands still
    (the window's currents keep cosine ~0.9) lowers tau by a fraction of the drop at an abrupt change."""
    obs, init = _rollout("pacman:mediumClassic", 1000, radius=1)
    ghost = obs[:, 3].flatten(1).sum(1)
    still = [t for t in range(1, len(obs)) if ghost[t - 1] == 0 and ghost[t] > 0 and not init[t]
             and (obs[t, [0, 1, 2, 4, 5]] == obs[t - 1, [0, 1, 2, 4, 5]]).all()]
    assert still
    tau = _first_layer_tau(_grid_core(obs.shape[1:], 5), _held(obs[still[0] - 1], obs[still[0]]))
    assert 0.0 < tau[HOLD - 1] - tau[HOLD] < 0.3


# ------------------------------------------------------------------ the readings of psi
def test_each_reading_compares_what_it_names():
    """Layer 0 of an mlp core: the current with its bias, without it, and the observation itself."""
    torch.manual_seed(0)
    x = torch.rand(2, 6)
    for psi in PSI_READINGS:
        core = make_model("osfd", (6,), 3, hidden_sizes=(8, 8), psi=psi)
        c = core.synapses[0](x)
        expected = {"current_bias": c, "synaptic": c - core.synapses[0].bias, "input": x}[psi]
        torch.testing.assert_close(core.leak_feature(0, c, x), expected, rtol=0, atol=0)


def test_the_input_reading_keeps_each_layer_input_as_its_state():
    core = make_model("osfd", (6, 3, 3), 4, backbone="grid", psi="input")
    assert core.feature_shapes == [(6, 3, 3), core.layer_shapes[0], core.layer_shapes[1]]
    packed = core.make_tensordict_primer().primers[core.feature_key].shape
    assert packed == (6 * 3 * 3 + core.layer_shapes[0].numel() + core.layer_shapes[1].numel(),)


def test_bad_readings_and_centres_name_themselves():
    with pytest.raises(ValueError, match="psi must be one of"):
        LIFParameters(adaptive=True, psi="membrane")
    with pytest.raises(ValueError, match=r"cos_center must lie in \[-1, 1\]"):
        LIFParameters(adaptive=True, cos_center=1.5)
    with pytest.raises(ValueError, match="tau_per_channel=False"):
        make_model("osfd", (6,), 3, hidden_sizes=(8,), psi="input", tau_per_channel=True)


def test_the_synaptic_reading_refuses_a_synapse_without_a_bias_attribute():
    class Scale(nn.Module):
        def forward(self, x):
            return 2 * x

    with pytest.raises(ValueError, match="synapse 0 .* has no .bias"):
        LIFCore([Scale()], None, (4,), params=LIFParameters(adaptive=True, psi="synaptic"))


def test_only_the_legacy_reading_passes_a_gradient_through_tau():
    torch.manual_seed(0)
    from tensordict import TensorDict

    for psi in PSI_READINGS:
        core = make_model("osfd", (6,), 3, hidden_sizes=(8,), psi=psi, backend="reference")
        td = TensorDict({"observation": torch.rand(4, 6), "is_init": torch.zeros(4, 1, dtype=torch.bool)}, [4])
        for k in core.state_keys:
            td[k] = torch.rand(4, *core._state_shapes[k]).requires_grad_()
        out = core(td)
        out["action_value"].sum().backward()
        grad = td[core.feature_key].grad
        assert (grad is not None and grad.abs().sum() > 0) == (psi == LEGACY_PSI), psi


def test_a_run_config_written_before_the_readings_reads_as_the_legacy_leak():
    old = OmegaConf.create({"model": {"family": "osfd", "tau_min": 0.1, "tau_max": 0.9, "beta": 5.0}})
    upgraded = upgrade_run_config(old).model
    assert upgraded.psi == LEGACY_PSI and upgraded.cos_center == 0.0 and upgraded.init == "default"
    new = OmegaConf.create({"model": {"family": "osfd", "psi": "input", "cos_center": 0.7}})
    assert upgrade_run_config(new).model.psi == "input" and new.model.cos_center == 0.7
    ann = OmegaConf.create({"model": {"family": "ann"}})
    assert "init" not in upgrade_run_config(ann).model
