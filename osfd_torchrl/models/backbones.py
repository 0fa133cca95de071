"""Layer stacks shared by every model family: the synapses only, no activation.

A backbone is a list of synaptic modules (each ``[N, *in] -> [N, *F]``) plus the width of the last
hidden layer. The ANN family puts ReLU between them, the spiking families put LIF neurons, DRQN
replaces the last one by an LSTM, so the three see the very same layer shapes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from torch import nn

BACKBONES = ("mlp", "grid", "image")


def _linear_from(in_shape: Sequence[int], width: int) -> nn.Module:
    lin = nn.Linear(math.prod(in_shape), width)
    return lin if len(in_shape) == 1 else nn.Sequential(nn.Flatten(1), lin)


def _conv_out(size: int, kernel: int, stride: int, padding: int = 0) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def make_synapses(backbone: str, obs_shape: Sequence[int], hidden_sizes: Sequence[int] = (512, 512)) -> list[nn.Module]:
    """Build the hidden synapses of a backbone for per-sample observations of ``obs_shape``.

    - ``mlp``: ``Linear`` layers of ``hidden_sizes`` (any observation shape, flattened).
    - ``grid`` (paper, DQN on grids ``[C, H, W]``): Conv 3x3/32/s1 (padding 1, so a radius-1 3x3
      window yields the paper's 256 features) -> Conv 2x2/64/s1 -> FC ``hidden_sizes[-1]``.
    - ``image`` (paper, PPO on ``[C, 84, 84]``): Conv 8x8/32/s4 -> 4x4/64/s2 -> 3x3/64/s1 -> FC.
    """
    obs_shape = tuple(int(s) for s in obs_shape)
    if backbone == "mlp":
        if not hidden_sizes:
            raise ValueError("the mlp backbone needs at least one hidden size")
        layers, shape = [], obs_shape
        for width in hidden_sizes:
            layers.append(_linear_from(shape, int(width)))
            shape = (int(width),)
        return layers
    if backbone not in ("grid", "image"):
        raise ValueError(f"unknown backbone {backbone!r}; expected one of {list(BACKBONES)}")
    if len(obs_shape) != 3:
        raise ValueError(f"the {backbone} backbone takes observations shaped [C, H, W], got {list(obs_shape)}")
    c, h, w = obs_shape
    width = int(hidden_sizes[-1]) if hidden_sizes else 512
    if backbone == "grid":
        convs = [(32, 3, 1, 1), (64, 2, 1, 0)]
    else:
        convs = [(32, 8, 4, 0), (64, 4, 2, 0), (64, 3, 1, 0)]
    layers = []
    for out_c, k, s, p in convs:
        nh, nw = _conv_out(h, k, s, p), _conv_out(w, k, s, p)
        if nh < 1 or nw < 1:
            raise ValueError(
                f"observation {list(obs_shape)} is too small for the {backbone} backbone "
                f"(conv {k}x{k}/s{s} would leave {nh}x{nw})"
            )
        layers.append(nn.Conv2d(c, out_c, k, s, p))
        c, h, w = out_c, nh, nw
    layers.append(_linear_from((c, h, w), width))
    return layers


def hidden_width(synapse: nn.Module) -> int:
    """Output width of a fully connected synapse (``Linear`` or ``Sequential(Flatten, Linear)``)."""
    lin = synapse[-1] if isinstance(synapse, nn.Sequential) else synapse
    if not isinstance(lin, nn.Linear):
        raise TypeError(f"expected a fully connected synapse, got {type(synapse).__name__}")
    return lin.out_features
