"""One factory for every model family (docs/design.md §1): ``make_model(family, obs_shape, num_outputs)``.

The spiking families are configurations of ``LIFCore``, not copies:

=============  =====  ==========  =========  ==================================================
family         carry  time_steps  leak       paper row
=============  =====  ==========  =========  ==================================================
ann            --     --          --         DQN / DDQN / PPO / SARSA (ReLU network)
qann           no     1           --         activation-quantized ANN (fig. 1c)
snn            no     T (4)       fixed 0.5  DSQN / SNN-DDQN / SNN-PPO
osfd_fixed     yes    1           fixed tau  OSFD w/o REPC (tau 0.1 / 0.5 / 0.9)
osfd           yes    1           adaptive   OSFD-DQN / DDQN / PPO / SARSA
drqn           LSTM   --          --         DRQN / DDRQN (LSTMModule's contract, LeanLSTMModule)
=============  =====  ==========  =========  ==================================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn

from ..modules import IS_INIT, LIFCore
from ..spiking.lif import LIFParameters
from .backbones import hidden_width, make_synapses
from .feedforward import FeedForward, relu_stack
from .recurrent import LeanLSTMModule

FAMILIES = ("ann", "qann", "snn", "osfd_fixed", "osfd", "drqn")

_LIF_OPTIONS = {"threshold", "surrogate", "detach_reset", "backend", "synapse_backend"}
_NEURON_FIELDS = {f.name for f in dataclasses.fields(LIFParameters)}
# Options each family accepts beyond backbone/hidden_sizes/keys; anything else is an error.
FAMILY_OPTIONS: dict[str, set[str]] = {
    "ann": set(),
    "qann": _LIF_OPTIONS,
    "snn": _LIF_OPTIONS | {"time_steps", "tau"},
    "osfd_fixed": _LIF_OPTIONS | {"tau"},
    "osfd": _LIF_OPTIONS | {"tau_min", "tau_max", "beta", "cos_center", "psi", "tau_per_channel"},
    "drqn": set(),
}


def _family_config(family: str, options: dict[str, Any]) -> dict[str, Any]:
    """LIFCore keyword arguments that define a spiking family (the neuron's constants as ``params``)."""
    cfg = {k: v for k, v in options.items() if k not in _NEURON_FIELDS}
    neuron = {k: v for k, v in options.items() if k in _NEURON_FIELDS}
    if family == "qann":
        cfg.update(carry=False, time_steps=1)
        neuron.update(tau=0.0)
    elif family == "snn":
        cfg.setdefault("time_steps", 4)
        cfg.update(carry=False)
    elif family == "osfd_fixed":
        cfg.update(carry=True, time_steps=1)
    elif family == "osfd":
        cfg.update(carry=True, time_steps=1)
        neuron.update(adaptive=True)
    cfg["params"] = LIFParameters(**neuron)
    return cfg


def make_model(
    family: str,
    obs_shape: Sequence[int],
    num_outputs: int,
    *,
    backbone: str = "mlp",
    hidden_sizes: Sequence[int] = (512, 512),
    in_key: NestedKey = "observation",
    out_key: NestedKey = "action_value",
    state_prefix: str | None = None,
    **options: Any,
) -> TensorDictModuleBase:
    """Build a model family as a TensorDict module reading ``in_key`` and writing ``out_key``.

    Args:
        family: one of ``FAMILIES``.
        obs_shape: per-sample observation shape (``[D]`` for mlp, ``[C, H, W]`` for grid/image).
        num_outputs: read-out width (number of actions for a Q-head, logits, 1 for a value).
        backbone: ``"mlp"``, ``"grid"`` or ``"image"`` (``models.backbones``).
        hidden_sizes: mlp widths; for grid/image the last entry is the FC width.
        state_prefix: prefix of recurrent-state keys (default ``"lif"``, ``"lstm"`` for drqn);
            give actor and critic different prefixes.
        options: family options (see ``FAMILY_OPTIONS``), e.g. ``tau=0.9`` for ``osfd_fixed``,
            ``time_steps=4`` for ``snn``, ``beta=5.0`` for ``osfd``.

    Returns:
        A module ready for ``QValueModule`` (out_key ``"action_value"``) or a policy/value head.
        Stateful families expose ``make_tensordict_primer()`` on their core.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown model family {family!r}; valid families: {', '.join(FAMILIES)}")
    unknown = set(options) - FAMILY_OPTIONS[family]
    if unknown:
        allowed = ", ".join(sorted(FAMILY_OPTIONS[family])) or "none"
        raise ValueError(
            f"model family {family!r} does not take option(s) {sorted(unknown)}; its options: {allowed}"
        )
    obs_shape = tuple(int(s) for s in obs_shape)
    synapses = make_synapses(backbone, obs_shape, hidden_sizes)
    readout = nn.Linear(hidden_width(synapses[-1]), int(num_outputs))

    if family == "ann":
        return FeedForward(relu_stack(synapses, readout), obs_shape, in_key, out_key)
    if family == "drqn":
        return _make_drqn(synapses, readout, obs_shape, in_key, out_key, state_prefix or "lstm")
    return LIFCore(
        synapses,
        readout,
        obs_shape,
        in_key=in_key,
        out_key=out_key,
        state_prefix=state_prefix or "lif",
        **_family_config(family, options),
    )


def _make_drqn(synapses, readout, obs_shape, in_key, out_key, prefix) -> TensorDictSequential:
    """DRQN: the backbone with its last FC layer replaced by an LSTM of the same width.

    The LSTM is ``LeanLSTMModule``: ``torchrl.modules.LSTMModule``'s keys, state layout, resets, primer
    and state-dict names (``1.lstm.*``), its results to float rounding, without oneDNN's per-call cost.
    """
    encoder = relu_stack(synapses[:-1])
    with torch.no_grad():
        enc_shape = encoder(torch.zeros(1, *obs_shape)).shape[1:]
    encoder.append(nn.Flatten(1))
    embed, feat = f"{prefix}_embed", f"{prefix}_features"
    h, c = f"{prefix}_h", f"{prefix}_c"
    lstm = LeanLSTMModule(
        input_size=math.prod(enc_shape),
        hidden_size=hidden_width(synapses[-1]),
        in_keys=[embed, h, c, IS_INIT],
        out_keys=[feat, ("next", h), ("next", c)],
    )
    return TensorDictSequential(
        FeedForward(encoder, obs_shape, in_key, embed),
        lstm,
        FeedForward(readout, (readout.in_features,), feat, out_key),
    )
