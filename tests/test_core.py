"""LIFCore as a TensorDict module: state keys, step and sequence mode, model families, errors."""

import pytest
import torch
from helpers import OBS, cartpole, lively, q_policy
from tensordict import TensorDict
from torchrl.envs import Compose, InitTracker
from torchrl.modules import set_recurrent_mode

from osfd_torchrl import FAMILIES, LIFCore, make_model
from osfd_torchrl.training.config import CONFIG_DIR, compose_config

pytestmark = pytest.mark.core


def _td(core, batch, init=False, fill=0.0):
    td = TensorDict({"observation": torch.randn(*batch, *core.input_shape),
                     "is_init": torch.full((*batch, 1), init)}, batch)
    for k in core.state_keys:
        td[k] = torch.full((*batch, *core._state_shapes[k]), fill)
    return td


def test_keys_follow_the_lstm_module_contract():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8, 6), state_prefix="actor")
    assert core.in_keys == ["observation", "actor_v", "actor_psi", "is_init"]
    assert core.out_keys == ["action_value", ("next", "actor_v"), ("next", "actor_psi")]
    primer = core.make_tensordict_primer()
    assert set(primer.primers.keys()) == set(core.state_keys)
    assert primer.primers["actor_v"].shape == (14,) and primer.primers["actor_psi"].shape == (14,)


def test_layer_views_give_each_layers_part_of_the_packed_state():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8, 6))
    packed = torch.arange(3 * 14.0).reshape(3, 14)
    v0, v1 = core.layer_views(packed, "v")
    assert v0.shape == (3, 8) and v1.shape == (3, 6)
    assert torch.equal(v0, packed[:, :8]) and torch.equal(v1, packed[:, 8:])
    assert torch.equal(core._pack([v0, v1], 1), packed)
    with pytest.raises(ValueError, match="a 'v' state ends in 14 values"):
        core.layer_views(packed[:, :10], "v")
    with pytest.raises(ValueError, match="kind must be 'v'"):
        core.layer_views(packed, "membrane")


def test_membrane_resets_at_episode_start():
    core = lively(make_model("osfd", (OBS,), 2, hidden_sizes=(16, 16)))
    fresh = _td(core, (5,), init=False, fill=0.0)
    stale = fresh.clone()
    for k in core.state_keys:
        stale[k] = torch.randn_like(stale[k]) * 3
    stale["is_init"][:] = True
    a, b = core(fresh), core(stale)
    assert torch.equal(a["action_value"], b["action_value"])
    for k in core.state_keys:
        assert torch.equal(a["next", k], b["next", k])
    # and the carried state does matter when the episode goes on
    stale["is_init"][:] = False
    assert not torch.allclose(core(stale)["action_value"], a["action_value"])


def test_residual_membrane_is_carried_to_the_next_step():
    core = lively(make_model("osfd_fixed", (OBS,), 2, hidden_sizes=(16,), tau=0.5))
    td = _td(core, (3,), fill=0.0)
    v0 = torch.rand(3, 16) * 0.9  # below threshold: carried potential is 0.5 * v0 on top of the current
    td["lif_v"] = v0
    out = core(td)
    current = core.synapses[0](td["observation"])
    u = current + 0.5 * v0
    assert torch.allclose(out["next", "lif_v"], u - (u > 1).float())


def test_step_by_step_rollout_equals_one_sequence_call_with_resets_inside():
    policy, core = q_policy("osfd")
    env = cartpole()
    env.append_transform(Compose(InitTracker(), core.make_tensordict_primer()))
    data = env.rollout(150, policy, break_when_any_done=False)
    assert data["is_init"][1:].any(), "the rollout should contain resets"
    assert core.layer_views(data["next", "lif_v"])[1].abs().sum() > 0, "membranes should be non-trivial"
    replay = data.exclude("action_value", "chosen_action_value", ("next", "lif_v"), ("next", "lif_psi"))
    with set_recurrent_mode(True):
        seq = core(replay.clone())
    torch.testing.assert_close(seq["action_value"], data["action_value"])
    for k in core.state_keys:
        torch.testing.assert_close(seq["next", k], data["next", k])
    # a [B, T] batch of the same data gives the same answer row by row
    with set_recurrent_mode(True):
        rows = core(torch.stack([replay, replay]).clone())
    torch.testing.assert_close(rows["action_value"][1], data["action_value"])


def test_sequence_mode_restarts_from_the_stored_state_at_is_init():
    core = lively(make_model("osfd", (OBS,), 2, hidden_sizes=(16,)))
    td = _td(core, (1, 6))
    td["is_init"][0, 3] = True
    for k in core.state_keys:
        td[k][0, 3] = torch.randn(td[k].shape[-1])
    with set_recurrent_mode(True):
        seq = core(td.clone())
    step_td = td[0, 3:4].clone()  # the tail, started from the stored state at t=3
    with set_recurrent_mode(True):
        tail = core(step_td)
    torch.testing.assert_close(seq["action_value"][0, 3], tail["action_value"][0])


def test_qann_output_does_not_depend_on_the_previous_step():
    core = lively(make_model("qann", (OBS,), 3, hidden_sizes=(16, 16)))
    assert core.state_keys == [] and core.in_keys == ["observation"]
    obs = torch.randn(7, OBS)
    with set_recurrent_mode(True):
        seq = core(TensorDict({"observation": obs}, [7]))["action_value"]
    alone = torch.stack([core(TensorDict({"observation": o}, []))["action_value"] for o in obs])
    torch.testing.assert_close(seq, alone)


def _copy_weights(src, dst):
    dst.load_state_dict(src.state_dict())
    return dst


def test_osfd_fixed_with_tau_zero_equals_qann():
    qann = lively(make_model("qann", (OBS,), 3, hidden_sizes=(16, 16)))
    osfd0 = _copy_weights(qann, make_model("osfd_fixed", (OBS,), 3, hidden_sizes=(16, 16), tau=0.0))
    td = _td(osfd0, (9,))
    for k in osfd0.state_keys:
        td[k] = torch.rand_like(td[k])  # whatever was carried, tau = 0 forgets it
    torch.testing.assert_close(osfd0(td.clone())["action_value"], qann(td.clone())["action_value"])


def test_snn_with_one_step_and_no_carry_equals_qann():
    qann = lively(make_model("qann", (OBS,), 3, hidden_sizes=(16, 16)))
    snn1 = _copy_weights(qann, make_model("snn", (OBS,), 3, hidden_sizes=(16, 16), time_steps=1))
    td = TensorDict({"observation": torch.randn(9, OBS)}, [9])
    torch.testing.assert_close(snn1(td.clone())["action_value"], qann(td.clone())["action_value"])


def test_snn_averages_the_last_layer_spikes_over_time_steps():
    snn = lively(make_model("snn", (OBS,), 3, hidden_sizes=(16,), time_steps=4, tau=0.5))
    x = torch.randn(5, OBS)
    c = snn.synapses[0](x)
    v, total = torch.zeros_like(c), torch.zeros_like(c)
    for _ in range(4):  # the neuron by hand: repeated input current, reset every decision
        u = 0.5 * v + c
        s = (u > 1).float()
        v, total = u - s, total + s
    expected = snn.readout(total / 4)
    torch.testing.assert_close(snn(TensorDict({"observation": x}, [5]))["action_value"], expected)


@pytest.mark.parametrize("family", ["qann", "snn", "osfd_fixed", "osfd"])
def test_gradients_reach_the_first_layer_through_the_surrogate(family):
    core = lively(make_model(family, (OBS,), 2, hidden_sizes=(16, 16)))
    td = _td(core, (4, 5))
    with set_recurrent_mode(True):
        core(td)["action_value"].square().sum().backward()
    grad = core.synapses[0].weight.grad
    assert grad is not None and torch.isfinite(grad).all() and grad.abs().sum() > 0


@pytest.mark.parametrize("backbone, shape", [("grid", (3, 3, 3)), ("grid", (2, 5, 5)), ("image", (3, 84, 84))])
def test_conv_backbones_for_every_family(backbone, shape):
    for family in FAMILIES:
        model = make_model(family, shape, 4, backbone=backbone)
        td = TensorDict({"observation": torch.rand(2, *shape), "is_init": torch.ones(2, 1, dtype=torch.bool)}, [2])
        if family == "drqn":
            td["lstm_h"] = torch.zeros(2, 1, 512)
            td["lstm_c"] = torch.zeros(2, 1, 512)
        elif isinstance(model, LIFCore):
            for k in model.state_keys:
                td[k] = torch.zeros(2, *model._state_shapes[k])
        assert model(td)["action_value"].shape == (2, 4)


def test_grid_backbone_gives_the_papers_256_features_for_radius_one():
    core = make_model("osfd", (3, 3, 3), 4, backbone="grid")
    assert [tuple(s) for s in core.layer_shapes] == [(32, 3, 3), (64, 2, 2), (512,)]
    assert core.synapses[2][-1].in_features == 256


def test_adaptive_tau_per_channel_on_conv_layers():
    core = make_model("osfd", (2, 5, 5), 4, backbone="grid", tau_per_channel=True)
    td = _td(core, (3,))
    assert core(td)["action_value"].shape == (3, 4)


# ------------------------------------------------------------------ bad input


def test_wrong_observation_shape_names_the_key_and_both_shapes():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8,))
    td = _td(core, (3,))
    td["observation"] = torch.randn(3, 5)
    with pytest.raises(ValueError, match=r"'observation'.*\(5,\).*expected per-sample shape \(4,\)"):
        core(td)
    ann = make_model("ann", (OBS,), 2, hidden_sizes=(8,))
    with pytest.raises(ValueError, match=r"'observation'.*\(5,\).*\(4,\)"):
        ann(td)


def test_missing_state_keys_say_to_add_the_primer():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8,))
    td = TensorDict({"observation": torch.randn(3, OBS), "is_init": torch.zeros(3, 1, dtype=torch.bool)}, [3])
    with pytest.raises(KeyError, match="make_tensordict_primer.*policy="):
        core(td)
    td = _td(core, (3,)).exclude("is_init")
    with pytest.raises(KeyError, match="InitTracker"):
        core(td)


def test_is_init_of_the_wrong_shape_names_the_shapes():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8,))
    td = _td(core, (3,))
    td["is_init"] = torch.zeros(3, 2, dtype=torch.bool)
    with pytest.raises(ValueError, match=r"'is_init' has shape \(3, 2\), expected \(3, 1\)"):
        core(td)
    td["is_init"] = torch.zeros(3, dtype=torch.bool)  # one flag per sample without the trailing dim: fine
    core(td)


@pytest.mark.parametrize("kwargs", [dict(tau_min=0.9, tau_max=0.1), dict(tau_min=-0.1), dict(tau_max=1.5)])
def test_bad_tau_range_is_rejected(kwargs):
    with pytest.raises(ValueError, match="tau_m"):
        make_model("osfd", (OBS,), 2, **kwargs)


def test_bad_fixed_tau_threshold_and_steps_are_rejected():
    with pytest.raises(ValueError, match="tau must lie in"):
        make_model("osfd_fixed", (OBS,), 2, tau=1.2)
    with pytest.raises(ValueError, match="threshold"):
        make_model("osfd", (OBS,), 2, threshold=0.0)
    with pytest.raises(ValueError, match="time_steps"):
        make_model("snn", (OBS,), 2, time_steps=0)


def test_unknown_family_lists_the_valid_ones():
    with pytest.raises(ValueError, match="ann, qann, snn, osfd_fixed, osfd, drqn"):
        make_model("lstm", (OBS,), 2)


def test_option_of_another_family_is_rejected_not_ignored():
    with pytest.raises(ValueError, match="'osfd' does not take option.*time_steps"):
        make_model("osfd", (OBS,), 2, time_steps=4)


def test_unknown_backbone_and_too_small_observation():
    with pytest.raises(ValueError, match="unknown backbone"):
        make_model("ann", (OBS,), 2, backbone="resnet")
    with pytest.raises(ValueError, match="too small"):
        make_model("osfd", (3, 20, 20), 2, backbone="image")


def test_recurrent_mode_without_a_time_dim_is_an_error():
    core = make_model("osfd", (OBS,), 2, hidden_sizes=(8,))
    with set_recurrent_mode(True), pytest.raises(ValueError, match="time dimension"):
        core(_td(core, ()))


def test_every_model_config_builds_its_family():

    from omegaconf import OmegaConf

    for path in sorted(CONFIG_DIR.joinpath("model").glob("[!_]*.yaml")):  # _lif.yaml: the shared defaults, no family
        cfg = OmegaConf.to_container(compose_config(f"model={path.stem}").model)
        family, backbone, hidden = cfg.pop("family"), cfg.pop("backbone"), cfg.pop("hidden_sizes")
        for key in ("init", "init_rate"):  # applied to the built network by training.learner.make_learner
            cfg.pop(key, None)
        assert backbone == "auto"  # the env's choice (training.builders.resolve_backbone): mlp for vectors
        model = make_model(family, (OBS,), 2, backbone="mlp", hidden_sizes=hidden, **cfg)
        assert family == path.stem and model is not None
