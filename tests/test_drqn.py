"""The DRQN baseline's LSTM (``LeanLSTMModule``) against TorchRL's ``LSTMModule`` on the same weights:
step mode with resets, recurrent mode with resets inside sequences, ``[N, 1]`` replay samples,
gradients, the primer, old checkpoints, input errors, and a short DQN training through ``train``."""

import contextlib
import copy
import warnings

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.envs import Compose, InitTracker
from torchrl.modules import LSTMModule, set_recurrent_mode
from torchrl.modules.utils import get_primers_from_module

from osfd_torchrl import make_model
from osfd_torchrl.models.recurrent import LeanLSTMModule
from osfd_torchrl.training.config import compose_config

IN, H = 7, 9
KEYS = {"in_keys": ["e", "h", "c", "is_init"], "out_keys": ["f", ("next", "h"), ("next", "c")]}
OUT = ["f", ("next", "h"), ("next", "c")]


def pair(num_layers: int = 1):
    """Our module and TorchRL's on one and the same nn.LSTM."""
    lean = LeanLSTMModule(IN, H, num_layers=num_layers, **KEYS)
    return lean, LSTMModule(lstm=lean.lstm, **KEYS)


def data(batch, num_layers: int = 1, p_init: float = 0.3) -> TensorDict:
    return TensorDict({"e": torch.randn(*batch, IN), "h": torch.randn(*batch, num_layers, H),
                       "c": torch.randn(*batch, num_layers, H), "is_init": torch.rand(*batch, 1) < p_init}, batch)


@contextlib.contextmanager
def onednn_off():
    """nn.LSTM on ATen's own kernels (what the single-step cell runs) instead of oneDNN's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # flags() also sets a TF32 option and warns that it has no GPU
        with torch.backends.mkldnn.flags(enabled=False):
            yield


def assert_same(a, b, exact: bool, keys=OUT):
    for k in keys:
        assert a[k].shape == b[k].shape, k
        if exact:
            assert torch.equal(a[k], b[k]), k
        else:
            torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6, msg=lambda m, k=k: f"{k}: {m}")


# ---------------------------------------------------------------------------------------------- step mode
@pytest.mark.parametrize("batch", [(6,), (2, 3), ()])
@pytest.mark.parametrize("num_layers", [1, 2])
def test_step_mode_equals_lstm_module_with_resets_in_the_batch(batch, num_layers):
    lean, ref = pair(num_layers)
    td = data(batch, num_layers)
    if batch == (6,):
        td["is_init"] = torch.tensor([[True], [False], [False], [True], [False], [True]])
    with torch.no_grad():
        ours, theirs = lean(td.clone()), ref(td.clone())
        assert_same(ours, theirs, exact=False)  # oneDNN's LSTM and ATen's cell: equal to float rounding
        with onednn_off():  # the same ATen kernels: bit for bit
            assert_same(lean(td.clone()), ref(td.clone()), exact=True)
    assert ours["f"].shape == (*batch, H) and ours["next", "h"].shape == (*batch, num_layers, H)
    # a reset sample computes from zeros, whatever its stored state
    zero = td.clone()
    zero["h"] = torch.where(zero["is_init"].unsqueeze(-1), 0.0, zero["h"])
    zero["c"] = torch.where(zero["is_init"].unsqueeze(-1), 0.0, zero["c"])
    with torch.no_grad():
        assert_same(lean(zero), ours, exact=True)


def test_step_mode_with_autograd_equals_lstm_module():
    lean, ref = pair()
    td = data((5,))
    assert_same(lean(td.clone()), ref(td.clone()), exact=False)


# ---------------------------------------------------------------------------------------------- recurrent mode
@pytest.mark.parametrize("batch", [(3, 6), (6,), (2, 2, 5)])
@pytest.mark.parametrize("resets", [True, False])
def test_recurrent_mode_sequences_equal_lstm_module_bit_for_bit(batch, resets):
    """[B, T] sequences from stored states (every step's stored state differs), with episode starts
    inside rows (split into trajectories, each from its own stored first state) or without."""
    lean, ref = pair()
    td = data(batch, p_init=0.0)
    if resets:
        td["is_init"][..., 2, :] = True  # a start inside every row
        td["is_init"][..., -1, :] = True  # and a one-step trajectory at the end
        td["is_init"].view(-1, batch[-1])[-1, 3] = True  # another one in the last row
    with set_recurrent_mode(True), torch.no_grad():
        ours, theirs = lean(td.clone()), ref(td.clone())
    assert_same(ours, theirs, exact=True)
    assert ours["f"].shape == (*batch, H) and ours["next", "h"].shape == (*batch, 1, H)
    if resets:  # the placeholders: each trajectory's final state at its last step, zeros elsewhere
        row = ours["next", "h"].reshape(-1, batch[-1], H)[0]
        assert (row[1] != 0).all() and (row[0] == 0).all()  # a trajectory ends at step 1 (step 2 starts one)


def test_stored_state_at_a_reset_inside_a_sequence_is_the_trajectory_start():
    """In recurrent mode nothing is zeroed: a trajectory starting inside a row starts from its stored state."""
    lean, _ = pair()
    td = data((1, 4), p_init=0.0)
    td["is_init"][0, 2] = True
    with set_recurrent_mode(True), torch.no_grad():
        whole = lean(td.clone())
        tail = lean(td[:, 2:].clone())
    assert torch.equal(whole["f"][:, 2:], tail["f"])
    assert torch.equal(whole["next", "h"][:, 2:], tail["next", "h"])


@pytest.mark.parametrize("num_layers", [1, 2])
def test_replay_samples_n_by_1_equal_lstm_module(num_layers):
    """[N, 1] single transitions: one step from the stored state, no reset at is_init."""
    lean, ref = pair(num_layers)
    td = data((8, 1), num_layers, p_init=0.5)
    with set_recurrent_mode(True), torch.no_grad():
        assert_same(lean(td.clone()), ref(td.clone()), exact=False)
        with onednn_off():
            assert_same(lean(td.clone()), ref(td.clone()), exact=True)
        # the stored state is used even where is_init is set
        zero = td.clone()
        zero["h"].zero_()
        assert not torch.equal(lean(zero)["f"], lean(td.clone())["f"])


@pytest.mark.parametrize("batch, resets", [((8, 1), False), ((3, 6), True), ((3, 6), False)])
def test_gradients_equal_lstm_module_in_recurrent_mode(batch, resets):
    lean = LeanLSTMModule(IN, H, **KEYS)
    ref = LSTMModule(lstm=copy.deepcopy(lean.lstm), **KEYS)
    td = data(batch, p_init=0.0)
    if resets:
        td["is_init"][:, 3] = True
        td["is_init"][1, 1] = True
    grads = []
    for module in (lean, ref):
        inputs = td.clone()
        for k in ("e", "h", "c"):
            inputs[k] = inputs[k].clone().requires_grad_(True)
        leaves = [inputs[k] for k in ("e", "h", "c")]
        with set_recurrent_mode(True):
            out = module(inputs)
        torch.manual_seed(1)  # the same weighting of every output, next state included (kept in the graph)
        loss = sum((out[k] * torch.randn_like(out[k])).sum() for k in OUT)
        loss.backward()
        grads.append([p.grad for p in module.lstm.parameters()] + [t.grad for t in leaves])
    for ours, theirs in zip(*grads):
        if batch[-1] > 1:  # sequences run nn.LSTM itself, as LSTMModule does
            assert torch.equal(ours, theirs)
        else:
            torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-5)


def test_recurrent_mode_needs_a_time_dimension():
    lean, _ = pair()
    with set_recurrent_mode(True), pytest.raises(ValueError, match="needs a time dimension"):
        lean(data(()))


# ---------------------------------------------------------------------------------------------- the model
def _lstm_module_model(model) -> TensorDictSequential:
    """The drqn model as it was built before: the same encoder and read-out around TorchRL's LSTMModule."""
    old = copy.deepcopy(model)
    lean = old[1]
    return TensorDictSequential(old[0], LSTMModule(lstm=lean.lstm, in_keys=lean.in_keys, out_keys=lean.out_keys),
                                old[2])


def _model_td(batch, width):
    return TensorDict({"observation": torch.randn(*batch, 6), "is_init": torch.rand(*batch, 1) < 0.3,
                       "lstm_h": torch.randn(*batch, 1, width), "lstm_c": torch.randn(*batch, 1, width)}, batch)


def test_drqn_model_uses_it_and_equals_the_lstm_module_model():
    model = make_model("drqn", (6,), 3, hidden_sizes=(16, 12))
    assert isinstance(model[1], LeanLSTMModule) and type(model[1].lstm) is nn.LSTM
    assert model.in_keys == ["observation", "lstm_h", "lstm_c", "is_init"]
    old = _lstm_module_model(model)
    with torch.no_grad():
        td = _model_td((4,), 12)
        assert_same(model(td.clone()), old(td.clone()), exact=False,
                    keys=["action_value", ("next", "lstm_h"), ("next", "lstm_c")])
        with set_recurrent_mode(True):
            td = _model_td((3, 5), 12)
            assert_same(model(td.clone()), old(td.clone()), exact=True,
                        keys=["action_value", ("next", "lstm_h"), ("next", "lstm_c")])


def test_state_dict_of_the_lstm_module_model_loads():
    torch.manual_seed(3)
    model = make_model("drqn", (6,), 3, hidden_sizes=(16, 12))
    torch.manual_seed(3)  # the same initial weights as the LSTMModule-based model drew
    old = _lstm_module_model(make_model("drqn", (6,), 3, hidden_sizes=(16, 12)))
    old_state = old.state_dict()
    assert list(model.state_dict()) == list(old_state)
    assert all(torch.equal(v, old_state[k]) for k, v in model.state_dict().items())
    with torch.no_grad():
        for p in old.parameters():
            p.add_(torch.randn_like(p))  # trained weights
    fresh = make_model("drqn", (6,), 3, hidden_sizes=(16, 12))
    fresh.load_state_dict(old.state_dict(), strict=True)
    td = _model_td((4,), 12)
    with torch.no_grad():
        torch.testing.assert_close(fresh(td.clone())["action_value"], old(td.clone())["action_value"],
                                   rtol=1e-5, atol=1e-6)


def test_primer_is_lstm_module_s_and_is_found_in_the_model():
    lean, ref = pair(num_layers=2)
    ours, theirs = lean.make_tensordict_primer(), ref.make_tensordict_primer()
    assert ours.primers == theirs.primers
    model = make_model("drqn", (6,), 3, hidden_sizes=(16, 12))
    primer = get_primers_from_module(model, warn=False)
    assert set(primer.primers.keys()) == {"lstm_h", "lstm_c"} and primer.primers["lstm_h"].shape == (1, 12)


def test_a_rollout_step_by_step_equals_one_recurrent_call():
    from helpers import cartpole, q_policy

    policy, model = q_policy("drqn", prefix="lstm")
    env = cartpole()
    env.append_transform(Compose(InitTracker(), model[1].make_tensordict_primer()))
    with torch.no_grad():
        roll = env.rollout(60, policy, break_when_any_done=False)  # episodes restart inside the rollout
        assert roll["is_init"][1:].any()
        again = roll.clone().exclude("action_value", "lstm_features", "lstm_embed", "next")
        with set_recurrent_mode(True):
            model(again)
    torch.testing.assert_close(again["action_value"], roll["action_value"], rtol=1e-5, atol=1e-6)


def test_forward_hooks_see_every_call_and_results_stay():
    model = make_model("drqn", (6,), 3, hidden_sizes=(16, 12))
    calls = []
    td = _model_td((4,), 12)
    with torch.no_grad():
        plain = model(td.clone())
        handle = model[1].lstm.register_forward_hook(lambda m, args, out: calls.append(args[0].shape))
        hooked = model(td.clone())
        handle.remove()
    assert calls == [(4, 1, 16)]  # what LSTMModule passed nn.LSTM: [N, 1, input]
    torch.testing.assert_close(hooked["action_value"], plain["action_value"], rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------------------------- errors
def test_bad_inputs_name_the_key_and_the_expected_shape():
    lean, _ = pair(num_layers=2)
    td = data((3,), num_layers=2)
    with pytest.raises(KeyError, match="'h'.*primer"):
        lean(td.clone().exclude("h"))
    with pytest.raises(KeyError, match="'is_init'.*InitTracker"):
        lean(td.clone().exclude("is_init"))
    with pytest.raises(KeyError, match="no input key 'e'"):
        lean(td.clone().exclude("e"))
    bad = td.clone()
    bad["c"] = torch.zeros(3, 1, H)
    with pytest.raises(ValueError, match=r"'c' has per-sample shape \(1, 9\), expected \(2, 9\)"):
        lean(bad)
    bad = td.clone()
    bad["e"] = torch.zeros(3, IN + 1)
    with pytest.raises(ValueError, match=r"'e' has per-sample shape \(8,\).*expected per-sample shape \(7,\)"):
        lean(bad)
    bad = td.clone()
    bad["is_init"] = torch.zeros(3, 2, dtype=torch.bool)
    with pytest.raises(ValueError, match="'is_init' has shape"):
        lean(bad)


def test_unsupported_lstms_are_refused():
    with pytest.raises(ValueError, match="bidirectional"):
        LeanLSTMModule(lstm=nn.LSTM(IN, H, batch_first=True, bidirectional=True), **KEYS)
    with pytest.raises(ValueError, match="batch_first"):
        LeanLSTMModule(lstm=nn.LSTM(IN, H), **KEYS)
    with pytest.raises(ValueError, match="out_keys"):
        LeanLSTMModule(IN, H, in_keys=KEYS["in_keys"], out_keys=["f"])


# ---------------------------------------------------------------------------------------------- training
def test_drqn_dqn_trains_a_few_hundred_frames(tmp_path):
    from osfd_torchrl.train import train

    cfg = compose_config(
        "algo=dqn", "model=drqn", "env=cartpole", "total_frames=200", "model.hidden_sizes=[32,32]",
        "eval.episodes=1", "logger.progress=false", "logger.log_interval=100", "checkpoint.interval=0",
        "collector.frames_per_batch=50", "algo.init_random_frames=50", "algo.batch_size=16")
    result = train(cfg, tmp_path)
    assert len(result["returns"]) == 1 and (tmp_path / "checkpoint.pt").exists()
    # its weights load back into a drqn model
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["learner"]["loss"]
    prefix = "value_network_params.module.0."  # the Q-network inside TensorDictSequential(net, QValueModule)
    model = make_model("drqn", (4,), 2, hidden_sizes=(32, 32))
    model.load_state_dict({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}, strict=True)


def test_drqn_with_one_hidden_size_feeds_the_observation_straight_to_the_lstm():
    net = make_model("drqn", (8,), 3, backbone="mlp", hidden_sizes=[16])  # no encoder layer before the LSTM
    td = TensorDict({"observation": torch.randn(4, 8), "is_init": torch.ones(4, 1, dtype=torch.bool),
                     "lstm_h": torch.zeros(4, 1, 16), "lstm_c": torch.zeros(4, 1, 16)}, [4])
    out = net(td)
    assert out["action_value"].shape == (4, 3) and out["next", "lstm_h"].shape[-1] == 16
