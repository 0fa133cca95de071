"""``LeanLSTMModule``: TorchRL's ``LSTMModule`` contract and results, without oneDNN's per-call cost.

On CPU, ``nn.LSTM`` runs float32 through oneDNN (``aten::mkldnn_rnn_layer`` and its backward), whose
fixed cost per call is several times the arithmetic of a small batch: for the 512-wide DRQN at batch
1, ~80% of an acting step and ~75% of a ``[1, 1]`` training step (forward + backward) is that kernel,
~4x what ATen's own LSTM cell takes for the same step (``torch.lstm_cell``: two ``linear`` calls and the
gates, what ``nn.LSTMCell`` runs); at batch 64 acting the two cost the same. So a single step (acting,
and ``[N, 1]`` replay samples in recurrent mode) runs the cell, layer by layer; a sequence of several
steps still runs ``nn.LSTM`` itself, as ``LSTMModule`` does (there the fixed cost is shared by the
steps, and the results are ``LSTMModule``'s bit for bit). The cell's results equal oneDNN's to float
rounding, and ``nn.LSTM``'s with oneDNN off bit for bit (tests/test_drqn.py).

What is kept from ``LSTMModule`` (``torchrl/modules/tensordict_module/rnn.py``):

- keys: ``in_keys = [value, h, c, "is_init"]``, ``out_keys = [out, ("next", h), ("next", c)]``;
  state layout ``[*B, num_layers, H]`` per step; ``make_tensordict_primer()`` gives the same primer
  (``torchrl.modules.utils.get_primers_from_module`` finds it);
- step mode: ``h``/``c`` are zeroed where ``is_init`` (a new episode), any batch shape;
- recurrent mode (``torchrl.modules.set_recurrent_mode(True)``), time the last batch dim: every row
  starts from its stored state at step 0 (no zeroing), and a row with ``is_init`` inside is split into
  trajectories, each started from the state stored at its first step (the pad backend's split,
  run packed); ``("next", h/c)`` hold each trajectory's final state at its last step and zeros
  elsewhere (LSTMModule's placeholders), with the graph kept (not detached);
- the LSTM is a submodule ``lstm`` (an ``nn.LSTM``, ``batch_first=True``): same state-dict names, so
  checkpoints of ``LSTMModule`` models load, and the energy meter's ``nn.LSTM`` hook still applies:
  while any forward hook watches ``lstm`` (or a global one is registered), every call goes through
  ``lstm(...)`` so the hook sees it.

Unlike ``LSTMModule``, a missing ``h``/``c`` is an error (``LSTMModule`` silently starts from zeros,
which hides a missing primer), as are wrong shapes, each naming the key and the shape expected.
Bidirectional and projected LSTMs are refused (use ``LSTMModule``).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase, unravel_key_list
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn

# torch keeps the global module hooks in these private dicts and has no public getter (LIFCore reads
# them too); a call with one registered goes through nn.LSTM.forward so the hook sees it
from torch.nn.modules.module import (
    _global_backward_hooks,
    _global_backward_pre_hooks,
    _global_forward_hooks,
    _global_forward_pre_hooks,
)
from torchrl.data import Unbounded
from torchrl.envs.transforms import TensorDictPrimer
from torchrl.modules import recurrent_mode as _global_recurrent_mode

from ..modules.checks import bad_state_shape_error, check_input_shape, missing_state_error
from ..modules.td_access import IS_INIT
from ..modules.td_access import fast_get as _get
from ..modules.td_access import fast_set as _set


class LeanLSTMModule(TensorDictModuleBase):
    """An ``nn.LSTM`` as a TensorDict module with ``torchrl.modules.LSTMModule``'s contract and results.

    Args:
        input_size / hidden_size / num_layers / bias / dropout / device: build a new ``nn.LSTM``
            (``batch_first=True``), as ``LSTMModule`` does; or pass
        lstm: an existing ``nn.LSTM`` (``batch_first=True``, unidirectional, no projection), e.g. the
            ``.lstm`` of an ``LSTMModule`` to run the same weights.
        in_keys: ``[value, h, c]`` or ``[value, h, c, "is_init"]`` (``"is_init"`` is appended).
        out_keys: ``[out, ("next", h), ("next", c)]``.
        default_recurrent_mode: mode used outside ``torchrl.modules.set_recurrent_mode``.

    Shapes: ``value [*B, input_size]``, ``h``/``c`` ``[*B, num_layers, hidden_size]``, ``is_init``
    ``[*B, 1]`` (or ``[*B]``); in recurrent mode ``*B`` ends with time.
    """

    def __init__(
        self,
        input_size: int | None = None,
        hidden_size: int | None = None,
        num_layers: int = 1,
        bias: bool = True,
        dropout: float = 0.0,
        *,
        in_keys: list[NestedKey],
        out_keys: list[NestedKey],
        lstm: nn.LSTM | None = None,
        device: torch.device | str | None = None,
        default_recurrent_mode: bool = False,
    ) -> None:
        super().__init__()
        if lstm is None:
            if not input_size or not hidden_size:
                raise ValueError("LeanLSTMModule needs input_size and hidden_size (or lstm=<an nn.LSTM>)")
            lstm = nn.LSTM(input_size, hidden_size, num_layers=num_layers, bias=bias, dropout=dropout,
                           batch_first=True, device=device)
        elif input_size is not None or hidden_size is not None:
            raise ValueError("LeanLSTMModule takes either lstm=<an nn.LSTM> or input_size/hidden_size, not both")
        if not isinstance(lstm, nn.LSTM):
            raise TypeError(f"LeanLSTMModule wraps an nn.LSTM, got {type(lstm).__name__}")
        if not lstm.batch_first:
            raise ValueError("LeanLSTMModule needs an nn.LSTM with batch_first=True (as LSTMModule does)")
        if lstm.bidirectional or lstm.proj_size:
            raise ValueError("LeanLSTMModule runs unidirectional LSTMs without projection; use "
                             "torchrl.modules.LSTMModule for bidirectional or proj_size > 0")
        in_keys, out_keys = unravel_key_list(list(in_keys)), unravel_key_list(list(out_keys))
        if len(in_keys) == 3:
            in_keys = [*in_keys, IS_INIT]
        if len(in_keys) != 4 or in_keys[3] != IS_INIT:
            raise ValueError(f"LeanLSTMModule expects in_keys [value, h, c] or [value, h, c, 'is_init'], "
                             f"got {in_keys}")
        if len(out_keys) != 3:
            raise ValueError(f"LeanLSTMModule expects out_keys [out, ('next', h), ('next', c)], got {out_keys}")
        self.lstm = lstm
        self.in_keys, self.out_keys = in_keys, out_keys
        self._default_recurrent_mode = bool(default_recurrent_mode)
        self.value_key, self.h_key, self.c_key = in_keys[:3]
        self.out_key, self.next_h_key, self.next_c_key = out_keys
        self.state_keys = [self.h_key, self.c_key]
        self.input_size, self.hidden_size, self.num_layers = lstm.input_size, lstm.hidden_size, lstm.num_layers
        self._state_shape = torch.Size((self.num_layers, self.hidden_size))
        self._shapes: dict[torch.Size, tuple[torch.Size, torch.Size, torch.Size]] = {}
        # names of each layer's (w_ih, w_hh, b_ih, b_hh), read from the module on every call: TorchRL's
        # losses swap parameters in (TensorDictParams.to_module), optimizers update them in place
        self._layer_weights = [tuple(names) + ((None, None) if len(names) == 2 else ())
                               for names in lstm._all_weights]
        self._param_dtype = lstm.weight_ih_l0.dtype

    # ------------------------------------------------------------------ the contract
    @property
    def recurrent_mode(self) -> bool:
        mode = _global_recurrent_mode()
        return self._default_recurrent_mode if mode is None else bool(mode)

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """LSTMModule's primer: ``h`` and ``c`` as ``[num_layers, hidden_size]`` zeros, expanded to the env batch."""
        for key, nxt in ((self.h_key, self.next_h_key), (self.c_key, self.next_c_key)):
            if _as_tuple(nxt) != ("next", *_as_tuple(key)):
                raise RuntimeError(f"make_tensordict_primer needs out_keys named ('next', <in_key>); got "
                                   f"in_keys={self.in_keys} and out_keys={self.out_keys}")
        return TensorDictPrimer({self.h_key: Unbounded(shape=self._state_shape),
                                 self.c_key: Unbounded(shape=self._state_shape)}, expand_specs=True)

    def _apply(self, fn, *args, **kwargs):
        out = super()._apply(fn, *args, **kwargs)
        self._param_dtype = self.lstm.weight_ih_l0.dtype  # .double(), .half(), .to(dtype)
        return out

    # ------------------------------------------------------------------ TensorDict plumbing
    def _read(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        batch = td.batch_size
        shapes = self._shapes.get(batch)
        if shapes is None:  # whole shapes per batch size: one Size comparison per key per call
            if len(self._shapes) > 64:
                self._shapes.clear()
            shapes = self._shapes[batch] = (batch + (self.input_size,), batch + self._state_shape, batch + (1,))
        x = _get(td, self.value_key)
        if x is None or x.shape != shapes[0]:
            x = check_input_shape(td, self.value_key, (self.input_size,), type(self).__name__)  # raises
        states = []
        for key in (self.h_key, self.c_key):
            s = _get(td, key)
            if s is None:
                raise missing_state_error(type(self).__name__, key, self.state_keys)
            if s.shape != shapes[1]:
                raise bad_state_shape_error(type(self).__name__, key, s.shape[len(batch):], self._state_shape)
            states.append(s)
        is_init = _get(td, IS_INIT)
        if is_init is None:
            raise missing_state_error(type(self).__name__, IS_INIT, self.state_keys)
        if is_init.shape != shapes[2] and is_init.shape != batch:
            raise ValueError(f"{type(self).__name__}: '{IS_INIT}' has shape {tuple(is_init.shape)}, expected "
                             f"{tuple(shapes[2])} (one flag per sample, as InitTracker writes it)")
        dtype = self._param_dtype
        h, c = states
        if x.dtype != dtype:
            x = x.to(dtype)
        if h.dtype != dtype or c.dtype != dtype:  # e.g. a float16 replay copy of the state
            h, c = h.to(dtype), c.to(dtype)
        if is_init.dtype != torch.bool:
            is_init = is_init.bool()
        return x, h, c, is_init

    def _write(self, td: TensorDictBase, out: torch.Tensor, h: torch.Tensor, c: torch.Tensor) -> None:
        _set(td, self.out_key, out)
        for key, val in ((self.next_h_key, h), (self.next_c_key, c)):
            if isinstance(key, tuple) and len(key) == 2 and key[0] == "next" and isinstance(key[1], str):
                nxt = _get(td, "next")
                if nxt is None:
                    td.set("next", td.empty())
                    nxt = _get(td, "next")
                _set(nxt, key[1], val)
            else:
                td.set(key, val)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        x, h, c, is_init = self._read(tensordict)
        if self.recurrent_mode:
            return self._forward_sequence(tensordict, x, h, c, is_init)
        batch = tensordict.batch_size
        nb = len(batch)
        if nb != 1:  # flat [N, ...]; one batch dim (the collector's) needs no reshapes
            n = batch.numel()
            x, h, c = x.reshape(n, self.input_size), h.reshape(n, *self._state_shape), c.reshape(n, *self._state_shape)
        init = is_init.reshape(-1, 1, 1)
        # a new episode starts from zeros (LSTMModule: torch.where(is_init, zeros, h)); on CPU, asking
        # whether any sample resets costs less than the two fills (on a GPU it would be a sync)
        if init.device.type != "cpu" or bool(init.any()):
            h, c = h.masked_fill(init, 0.0), c.masked_fill(init, 0.0)
        out, h, c = self._step(x, h, c)
        if nb != 1:
            out = out.reshape(*batch, self.hidden_size)
            h, c = h.reshape(*batch, *self._state_shape), c.reshape(*batch, *self._state_shape)
        self._write(tensordict, out, h, c)
        return tensordict

    # ------------------------------------------------------------------ the arithmetic
    def _step(self, x: torch.Tensor, h: torch.Tensor, c: torch.Tensor):
        """One step from ``x [N, I]``, ``h``/``c`` ``[N, L, H]``: returns the output ``[N, H]`` and the new state."""
        lstm = self.lstm
        if _hooked(lstm):  # what LSTMModule runs: nn.LSTM on [N, 1, I], state [L, N, H]
            y, (hn, cn) = lstm(x.unsqueeze(1), (h.transpose(0, 1).contiguous(), c.transpose(0, 1).contiguous()))
            return y.squeeze(1), hn.transpose(0, 1), cn.transpose(0, 1)
        hs, cs = [], []
        last = self.num_layers - 1
        for layer, (w_ih, w_hh, b_ih, b_hh) in enumerate(self._layer_weights):
            hy, cy = torch.lstm_cell(x, (h[:, layer], c[:, layer]), getattr(lstm, w_ih), getattr(lstm, w_hh),
                                     None if b_ih is None else getattr(lstm, b_ih),
                                     None if b_hh is None else getattr(lstm, b_hh))
            hs.append(hy)
            cs.append(cy)
            # nn.LSTM's dropout: on every layer's output but the last, in training mode
            x = nn.functional.dropout(hy, lstm.dropout, True) if layer < last and lstm.dropout and lstm.training else hy
        if last == 0:
            return x, hs[0].unsqueeze(1), cs[0].unsqueeze(1)
        return x, torch.stack(hs, 1), torch.stack(cs, 1)

    def _forward_sequence(self, td, x, h, c, is_init) -> TensorDictBase:
        batch = td.batch_size
        if not batch:
            raise ValueError(f"{type(self).__name__} in recurrent mode needs a time dimension (the last batch "
                             "dim); got a tensordict with batch_size=[]")
        T = batch[-1]
        lead = math.prod(batch[:-1])
        shape = self._state_shape
        x, h, c = x.reshape(lead, T, self.input_size), h.reshape(lead, T, *shape), c.reshape(lead, T, *shape)
        if T == 1:  # single transitions (replay samples [N, 1]): one step from the stored state, no reset
            out, hn, cn = self._step(x[:, 0], h[:, 0], c[:, 0])
            out, hn, cn = out.unsqueeze(1), hn.unsqueeze(1), cn.unsqueeze(1)
        else:
            init = is_init.reshape(lead, T)
            if bool(init[:, 1:].any()):
                out, hn, cn = self._run_split(x, h, c, init)
            else:  # LSTMModule's own call: nn.LSTM over each row, from the state stored at its first step
                y, (hT, cT) = self.lstm(x, (_layers_first(h[:, 0]), _layers_first(c[:, 0])))
                out = y
                # the final state at the last step, zeros before it (LSTMModule's placeholders)
                hn, cn = (torch.stack([torch.zeros_like(s)] * (T - 1) + [s], 1)
                          for s in (hT.transpose(0, 1), cT.transpose(0, 1)))
        self._write(td, out.reshape(*batch, self.hidden_size), hn.reshape(*batch, *shape), cn.reshape(*batch, *shape))
        return td

    def _run_split(self, x, h, c, init):
        """Rows ``[lead, T]`` with episode starts inside: one packed ``nn.LSTM`` call over the trajectories
        (LSTMModule's pad backend: each trajectory starts from the state stored at its first step)."""
        lead, T = init.shape
        m = lead * T
        start = init.clone()
        start[:, 0] = True  # every row starts a trajectory
        start = start.reshape(m)
        starts = start.nonzero().squeeze(1)  # [K], row-major: LSTMModule's order of trajectories
        traj = start.cumsum(0) - 1  # trajectory of each step
        pos = torch.arange(m, device=x.device) - starts[traj]  # step within it
        lengths = torch.diff(starts, append=starts.new_tensor([m]))
        k, longest = starts.numel(), int(lengths.max())
        flat_x = x.reshape(m, self.input_size)
        padded = flat_x.new_zeros(k, longest, self.input_size).index_put((traj, pos), flat_x)
        flat_h, flat_c = h.reshape(m, *self._state_shape), c.reshape(m, *self._state_shape)
        hidden = (_layers_first(flat_h[starts]), _layers_first(flat_c[starts]))
        packed = nn.utils.rnn.pack_padded_sequence(padded, lengths.cpu(), batch_first=True, enforce_sorted=False)
        packed_y, (hT, cT) = self.lstm(packed, hidden)
        y, _ = nn.utils.rnn.pad_packed_sequence(packed_y, batch_first=True, total_length=longest)
        out = y[traj, pos].reshape(lead, T, self.hidden_size)
        ends = starts + lengths - 1  # each trajectory's final state at its last step, zeros elsewhere
        hn, cn = (flat_h.new_zeros(m, *self._state_shape).index_put((ends,), s.transpose(0, 1)) for s in (hT, cT))
        return out, hn.reshape(lead, T, *self._state_shape), cn.reshape(lead, T, *self._state_shape)

    def extra_repr(self) -> str:
        return f"state_keys={self.state_keys}, default_recurrent_mode={self._default_recurrent_mode}"

    def __repr__(self) -> str:
        body = nn.Module.__repr__(self)
        return f"{body[:-1]}  in_keys={self.in_keys},\n  out_keys={self.out_keys}\n)"


def _hooked(m: nn.Module) -> bool:
    """Whether a hook must see the call (the cell path would skip ``nn.LSTM.forward``)."""
    return bool(_global_forward_hooks or _global_forward_pre_hooks or _global_backward_hooks
                or _global_backward_pre_hooks or m._forward_hooks or m._forward_pre_hooks
                or m._backward_hooks or m._backward_pre_hooks)


def _layers_first(s: torch.Tensor) -> torch.Tensor:
    """``[N, L, H]`` state as ``nn.LSTM`` takes it: ``[L, N, H]``, contiguous."""
    return s.transpose(0, 1).contiguous()


def _as_tuple(key: NestedKey) -> tuple:
    return key if isinstance(key, tuple) else (key,)
