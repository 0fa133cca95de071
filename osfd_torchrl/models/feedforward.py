"""Stateless TensorDict wrappers for the ANN family and for encoders in front of an LSTM."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn

from ..modules.checks import check_input_shape
from ..modules.td_access import fast_get as _get
from ..modules.td_access import fast_set as _set


class FeedForward(TensorDictModuleBase):
    """``out_key = net(in_key)`` over any batch shape, checking the per-sample input shape.

    Conv layers need one batch dim, so ``[*B, *input_shape]`` is flattened to ``[N, ...]`` and back.
    """

    def __init__(self, net: nn.Module, input_shape: Sequence[int], in_key: NestedKey, out_key: NestedKey) -> None:
        super().__init__()
        self.net = net
        self.input_shape = torch.Size(input_shape)
        self.in_key, self.out_key = in_key, out_key
        self.in_keys, self.out_keys = [in_key], [out_key]
        self._param_dtype = self._dtype()

    def _dtype(self) -> torch.dtype | None:
        """The parameters' dtype, the input's is cast to; None for a net without parameters (drqn's encoder
        with one hidden size is a bare ``Flatten``: the observation goes to the LSTM as it is)."""
        first = next(self.net.parameters(), None)
        return None if first is None else first.dtype

    def _apply(self, fn, *args, **kwargs):
        out = super()._apply(fn, *args, **kwargs)
        self._param_dtype = self._dtype()
        return out

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        x = _get(tensordict, self.in_key)
        if x is None or x.shape[tensordict.batch_dims:] != self.input_shape:
            x = check_input_shape(tensordict, self.in_key, self.input_shape, type(self).__name__)  # raises
        if self._param_dtype is not None and x.dtype != self._param_dtype:
            x = x.to(self._param_dtype)
        batch = tensordict.batch_size
        if len(batch) == 1:
            _set(tensordict, self.out_key, self.net(x))
        else:
            y = self.net(x.reshape(-1, *self.input_shape))
            _set(tensordict, self.out_key, y.reshape(*batch, *y.shape[1:]))
        return tensordict


def relu_stack(synapses: Sequence[nn.Module], readout: nn.Module | None = None) -> nn.Sequential:
    """``synapse -> ReLU`` for every synapse, then the read-out (if any)."""
    layers: list[nn.Module] = []
    for syn in synapses:
        layers += [syn, nn.ReLU()]
    if readout is not None:
        layers.append(readout)
    return nn.Sequential(*layers)
