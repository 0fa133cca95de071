"""``LIFCore``: a stack of synapses with LIF neurons whose membranes live in the TensorDict.

The module holds parameters only. Membrane potentials (and, with the adaptive leak, the previous
step's feature) are read from state keys and written to ``("next", key)``, the contract of TorchRL's
``LSTMModule``: collectors carry them through ``TensorDictPrimer`` + ``InitTracker``, replay buffers
store them with the transition, and losses recompute from them. Like the LSTM's ``h`` and ``c``, the
state is two keys whatever the depth: every layer's membrane flattened side by side in one, every
layer's feature in the other (each key is read, reset, stored and gathered once per step, not once per
layer); ``core.layer_views`` gives the per-layer tensors back. Every spiking model family is a
configuration of this one class (``osfd_torchrl.models.FAMILIES``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn

# torch keeps the global forward hooks (nn.modules.module.register_module_forward_hook) in these
# private dicts and has no public getter; the one-call steps must step aside while any is registered
# (tests/test_backend.py::test_global_forward_hooks_send_the_step_to_the_layer_path fails if they move)
from torch.nn.modules.module import _global_forward_hooks, _global_forward_pre_hooks
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import TensorDictPrimer
from torchrl.modules import recurrent_mode as _global_recurrent_mode

from ..spiking import backend as _backend
from ..spiking import get_surrogate
from ..spiking.layer import fused_layer_step, reference_layer_step
from ..spiking.lif import LIFParameters
from ..spiking.stack import fused_stack_step, fused_stack_train_step, synapse_geometry
from ..spiking.surrogate import SpikeFn
from .checks import bad_state_shape_error, check_input_shape, missing_state_error
from .td_access import IS_INIT
from .td_access import fast_get as _get
from .td_access import fast_set as _set


class _ReadOnlyParam:
    """``core.tau`` and friends: read from ``core.params``; assigning one is an error, not a silent no-op."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, core, owner=None):
        return self if core is None else getattr(core._params, self.name)

    def __set__(self, core, value) -> None:
        raise AttributeError(f"{type(core).__name__}.{self.name} is read-only: the neuron's constants are one "
                             f"frozen LIFParameters (core.params); build a new core with "
                             f"params=dataclasses.replace(core.params, {self.name}=...)")


class LIFCore(TensorDictModuleBase):
    """Synaptic layers, each followed by LIF neurons, and an optional non-spiking read-out.

    Per decision: ``c = synapse_l(spikes_{l-1})`` (``x`` for the first layer, direct encoding),
    then ``lif_step`` with leak ``tau`` (fixed, or ``adaptive_tau(c_t, c_{t-1})``). With
    ``time_steps > 1`` the input current is repeated and the read-out sees the spike average.

    Args:
        synapses: one module per LIF layer mapping ``[N, *in]`` to the current ``[N, *F_l]``.
        readout: module applied to the last layer's spikes (averaged over time steps), or None to
            output the spikes themselves.
        input_shape: per-sample shape of ``in_key`` (checked on every call).
        in_key / out_key: input and output keys.
        state_prefix: state keys are ``f"{prefix}_v"`` (every layer's membrane, ``[*B, sum_l |F_l|]``)
            and ``f"{prefix}_psi"`` (every layer's previous feature, adaptive leak only). Use distinct
            prefixes for actor and critic.
        params: the neuron's constants (threshold, fixed or adaptive leak of paper eq. 15,
            detach_reset), one frozen ``LIFParameters``; read back as ``core.params`` (and read-only
            properties such as ``core.tau``): build a new core to change them.
        tau_per_channel: one adaptive tau per channel (conv) or per neuron (linear) instead of one
            per sample and layer.
        time_steps: simulation steps per decision (1 for OSFD, T for a vanilla SNN).
        carry: keep the residual membrane across decisions (state keys); False resets every
            decision and makes the core stateless.
        surrogate: ``"atan"``, ``"sigmoid"`` or a callable spike function.
        backend: ``"auto"`` (default: the fused C++ kernel wherever it can run, else the reference),
            ``"reference"`` (PyTorch composition: any dtype/device, vmap, compile) or ``"fused"``
            (the kernel or an error); see ``osfd_torchrl.spiking.backend`` and docs/design.md §6.
        synapse_backend: how a fused linear core's acting step runs the synapses that see spikes:
            ``"auto"`` (a cost model picks per call), ``"dense"`` or ``"event"`` (event-driven).
        default_recurrent_mode: mode used outside ``torchrl.modules.set_recurrent_mode``.
        check_finite: refuse (``ValueError`` naming the key) an input or a state holding a NaN or an
            infinity, which would otherwise give finite outputs and a NaN membrane that silences the layer
            for the rest of the episode. Off by default: it adds a pass over every input and state per
            call (~2x a batch-1 acting step here); the training entry point has its own guard. A plain
            attribute: ``core.check_finite = True`` switches it on for a built core.

    Shapes: step mode takes any batch ``[*B]``; sequence mode takes ``[*B, T]`` with time last
    (a 1-d tensordict is one sequence; replay single transitions as ``sample.unsqueeze(-1)``).
    In sequence mode ``("next", state)`` is written detached (it is the target pass's input).
    """

    def __init__(
        self,
        synapses: Sequence[nn.Module],
        readout: nn.Module | None,
        input_shape: Sequence[int],
        *,
        in_key: NestedKey = "observation",
        out_key: NestedKey = "action_value",
        state_prefix: str = "lif",
        params: LIFParameters | None = None,
        tau_per_channel: bool = False,
        time_steps: int = 1,
        carry: bool = True,
        surrogate: str | SpikeFn = "atan",
        backend: str = "auto",
        synapse_backend: str = "auto",
        default_recurrent_mode: bool = False,
        check_finite: bool = False,
    ) -> None:
        super().__init__()
        if len(synapses) == 0:
            raise ValueError("LIFCore needs at least one synapse (LIF layer)")
        params = LIFParameters() if params is None else params
        if not isinstance(params, LIFParameters):
            raise TypeError(f"params must be a LIFParameters, got {type(params).__name__}")
        if int(time_steps) != time_steps or time_steps < 1:
            raise ValueError(f"time_steps must be a positive integer, got {time_steps}")
        self.synapses = nn.ModuleList(synapses)
        self.readout = readout
        self.input_shape = torch.Size(input_shape)
        object.__setattr__(self, "_params", params)
        self.tau_per_channel = bool(tau_per_channel)
        self.time_steps = int(time_steps)
        self.carry = bool(carry)
        self.surrogate = get_surrogate(surrogate)
        _backend.check_backend(backend, synapse_backend, self.surrogate)
        self.backend, self.synapse_backend = backend, synapse_backend
        self._default_recurrent_mode = bool(default_recurrent_mode)
        self.check_finite = bool(check_finite)
        self.in_key, self.out_key, self.state_prefix = in_key, out_key, state_prefix

        self.layer_shapes = self._infer_layer_shapes()
        in_shapes = [self.input_shape, *self.layer_shapes[:-1]]
        psi_reading = params.psi if params.adaptive else None
        if psi_reading == "input" and self.tau_per_channel:
            raise ValueError("psi='input' compares each layer's whole input, which has other channels than the "
                             "layer: it takes one tau per sample and layer (tau_per_channel=False)")
        # psi's shape per layer: the layer's (its current, with or without bias) or its input's
        self.feature_shapes = in_shapes if psi_reading == "input" else list(self.layer_shapes)
        self._biases = _synapse_biases(self.synapses) if psi_reading == "synaptic" else ()
        # trailing dims one cosine spans: the whole feature, or each channel / neuron
        self._feature_dims = [len(s) - (1 if self.tau_per_channel else 0) for s in self.feature_shapes]
        self._groups = [s.numel() // s[len(s) - d:].numel() for s, d in zip(self.feature_shapes, self._feature_dims)]
        self._kind = _backend.surrogate_kind(self.surrogate)
        self._may_fuse = backend != "reference" and self._kind is not None
        self._param_dtype = next(self.parameters()).dtype
        # plain-tuple view of the submodules: nn.Module attribute lookup costs ~0.4 us a time, which
        # adds up on the batch-1 acting path (parameters still live in self.synapses / self.readout)
        object.__setattr__(self, "_synapse_tuple", tuple(self.synapses))
        # Linear / Conv2d synapses (a Linear may flatten its input first) and a Linear read-out: a step
        # can run as one C++ call on the modules themselves
        kernel_synapses = [_kernel_synapse(m, len(shape)) for m, shape in zip(self.synapses, in_shapes)]
        self._one_call = all(m is not None for m in kernel_synapses) and (
            readout is None or (type(readout) is nn.Linear and len(self.layer_shapes[-1]) == 1))
        object.__setattr__(self, "_stack_synapses", tuple(kernel_synapses) if self._one_call else ())
        self._geometry = synapse_geometry(kernel_synapses) if self._one_call else ()
        self._flatten_input = self._one_call and kernel_synapses[0] is not self.synapses[0]
        hooked = [*self.synapses, *([readout] if readout is not None else [])]
        for m in self.synapses:  # a hook on the Flatten or on the Linear inside must see every call too
            if type(m) is nn.Sequential:
                hooked += list(m)
        object.__setattr__(self, "_hooked", tuple(hooked))
        self.membrane_key = f"{state_prefix}_v" if self.carry else None
        self.feature_key = f"{state_prefix}_psi" if self.carry and self.adaptive else None
        self.state_keys = [k for k in (self.membrane_key, self.feature_key) if k is not None]
        # each state key holds its layers flattened side by side: (sizes, per-layer shapes)
        self._layout = {"v": ([s.numel() for s in self.layer_shapes], list(self.layer_shapes)),
                        "psi": ([s.numel() for s in self.feature_shapes], list(self.feature_shapes))}
        self._state_shapes = {k: torch.Size([sum(self._layout[w][0])])
                              for k, w in ((self.membrane_key, "v"), (self.feature_key, "psi")) if k is not None}
        self._full_state_shapes: dict[torch.Size, list[torch.Size]] = {}
        self.in_keys = [in_key, *self.state_keys] + ([IS_INIT] if self.state_keys else [])
        self.out_keys = [out_key, *[("next", k) for k in self.state_keys]]

    # ------------------------------------------------------------------ the neuron's constants
    @property
    def params(self) -> LIFParameters:
        """The neuron's constants (frozen; build a new core to change them)."""
        return self._params

    threshold = _ReadOnlyParam()
    tau = _ReadOnlyParam()
    adaptive = _ReadOnlyParam()
    tau_min = _ReadOnlyParam()
    tau_max = _ReadOnlyParam()
    beta = _ReadOnlyParam()
    cos_center = _ReadOnlyParam()
    psi = _ReadOnlyParam()
    detach_reset = _ReadOnlyParam()

    # ------------------------------------------------------------------ construction helpers
    def _infer_layer_shapes(self) -> list[torch.Size]:
        shapes, x = [], torch.zeros(1, *self.input_shape)
        with torch.no_grad():
            for i, syn in enumerate(self.synapses):
                try:
                    x = syn(x)
                except RuntimeError as err:
                    raise ValueError(
                        f"synapse {i} ({type(syn).__name__}) cannot take input of shape "
                        f"{tuple(x.shape[1:])}: {err}"
                    ) from err
                shapes.append(x.shape[1:])
        return shapes

    def _apply(self, fn, *args, **kwargs):
        out = super()._apply(fn, *args, **kwargs)
        self._param_dtype = next(self.parameters()).dtype  # .double(), .half(), .to(dtype)
        return out

    @property
    def recurrent_mode(self) -> bool:
        mode = _global_recurrent_mode()
        return self._default_recurrent_mode if mode is None else bool(mode)

    def layer_views(self, state: torch.Tensor, kind: str = "v") -> list[torch.Tensor]:
        """Per layer, its part of a state key's tensor ``state: [*B, sum_l |F_l|]``: ``[*B, *F_l]`` each
        (views where the memory allows, copies otherwise). ``kind``: ``"v"`` (``core.membrane_key``, shapes
        ``core.layer_shapes``) or ``"psi"`` (``core.feature_key``, shapes ``core.feature_shapes``)."""
        if kind not in self._layout:
            raise ValueError(f"kind must be 'v' (membranes) or 'psi' (features), got {kind!r}")
        sizes = self._layout[kind][0]
        if state.shape[-1:] != (sum(sizes),):
            raise ValueError(f"{type(self).__name__}.layer_views: a {kind!r} state ends in {sum(sizes)} values "
                             f"(layers of {sizes}), got shape {tuple(state.shape)}")
        return self._views(state, kind)

    def _views(self, state: torch.Tensor, kind: str) -> list[torch.Tensor]:
        """``layer_views`` without its checks, for a state ``_read_states`` has already checked."""
        sizes, shapes = self._layout[kind]
        batch = state.shape[:-1]
        parts = state.split(sizes, -1) if len(sizes) > 1 else (state,)
        return [p.reshape(*batch, *s) for p, s in zip(parts, shapes)]

    def _pack(self, layers: list[torch.Tensor], nb: int) -> torch.Tensor:
        """Inverse of ``layer_views``: per-layer ``[*B, *F_l]`` (``nb`` batch dims) to ``[*B, sum_l |F_l|]``."""
        flat = [t.flatten(nb) for t in layers]
        return flat[0] if len(flat) == 1 else torch.cat(flat, -1)

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """Primer for exactly this core's state keys: zeros at reset, expanded to the env batch."""
        spec = Composite({k: Unbounded(shape=self._state_shapes[k]) for k in self.state_keys})
        return TensorDictPrimer(spec, default_value=0.0, expand_specs=True)

    # ------------------------------------------------------------------ the neuron loop
    def _decide(
        self,
        x: torch.Tensor,
        v: list[torch.Tensor | None],
        psi: list[torch.Tensor | None],
        init: torch.Tensor | None,
    ) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
        """One decision on a flat batch ``x: [N, *input_shape]``; returns (output, v_next, psi_next).

        ``init`` (bool ``[N]`` or ``[N, 1]``, step mode only) marks samples whose episode starts here.
        """
        if x.shape[0] == 0:  # an empty batch: outputs of the right shapes, nothing computed
            return self._empty_decision(x)
        fused = self._may_fuse and _backend.can_fuse(x)
        if not fused and self.backend == "fused":
            raise RuntimeError(f"{type(self).__name__}(backend='fused') cannot run this call: "
                               f"{_backend.why_not_fused(x)} (use backend='auto' or 'reference')")
        if fused and self._one_call and not self._has_hooks():
            flat = x.flatten(1) if self._flatten_input else x
            if not torch.is_grad_enabled():
                return fused_stack_step(flat, self._stack_synapses, self.readout, v, psi, init, self._groups,
                                        self._geometry, self.time_steps, self._params, self._synapse_mode())
            if self.time_steps == 1:  # one autograd node instead of one per synapse and layer
                return fused_stack_train_step(flat, self._stack_synapses, self.readout, v, psi, init, self._groups,
                                              self._geometry, self._params, self._kind, self.surrogate.alpha)
        params, synapses, adaptive = self._params, self._synapse_tuple, self._params.adaptive
        c_in = synapses[0](x)  # direct encoding: the same input current at every time step
        acc = None
        for _ in range(self.time_steps):
            h = None
            new_v, new_psi = [], []
            for i, syn in enumerate(synapses):
                c = c_in if i == 0 else syn(h)
                p = psi[i] if adaptive else None
                f = self.leak_feature(i, c, x if i == 0 else h) if adaptive else None
                if fused:
                    h, v_next = fused_layer_step(c, v[i], p, init, self._groups[i], params, self._kind,
                                                 self.surrogate.alpha, None if f is c else f)
                else:
                    h, v_next = reference_layer_step(c, v[i], p, init, params, self.surrogate,
                                                     self._feature_dims[i], None if f is c else f)
                new_v.append(v_next)
                new_psi.append(c if f is None else f)
            v, psi, init = new_v, new_psi, None
            acc = h if acc is None else acc + h
        if self.time_steps > 1:
            acc = acc / self.time_steps
        out = acc if self.readout is None else self.readout(acc)
        return out, v, psi

    def _empty_decision(self, x: torch.Tensor):
        """``_decide``'s outputs for a batch of 0 samples (flattening a conv map of 0 samples is ambiguous)."""
        h = torch.zeros(1, *self.input_shape, dtype=x.dtype, device=x.device)
        for syn in self._synapse_tuple:  # with autograd where it is on: an empty loss still backpropagates
            h = syn(h)
        out = h if self.readout is None else self.readout(h)
        empty = [torch.zeros(0, *s, dtype=x.dtype, device=x.device) for s in self.layer_shapes]
        feats = [torch.zeros(0, *s, dtype=x.dtype, device=x.device) for s in self.feature_shapes]
        return out[:0], empty, feats

    def leak_feature(self, layer: int, current: torch.Tensor, layer_input: torch.Tensor) -> torch.Tensor:
        """psi of ``layer`` (``params.psi``) from its current ``[N, *F]`` and its input ``[N, *in]``: the
        current itself (legacy), the current less the synapse's bias, or the input, detached."""
        reading = self._params.psi
        if reading == "current_bias":
            return current
        if reading == "input":
            return layer_input.detach()
        b = self._biases[layer].get()
        if b is None:
            return current.detach()
        return (current - b.reshape(b.shape[0], *([1] * (current.dim() - 2)))).detach()

    def _synapse_mode(self) -> int:
        """The kernel's synapse mode for this call (``auto`` follows ``OSFD_EVENT`` / ``set_event_synapses``)."""
        mode = self.synapse_backend
        if mode == "auto" and not _backend.event_synapses_enabled():
            mode = "dense"
        return _backend.SYNAPSE_MODE[mode]

    def _has_hooks(self) -> bool:
        """Whether a forward hook watches a synapse or the read-out (the C++ step would skip it)."""
        if _global_forward_hooks or _global_forward_pre_hooks:
            return True
        return any(m._forward_hooks or m._forward_pre_hooks for m in self._hooked)

    # ------------------------------------------------------------------ TensorDict plumbing
    def _read_input(self, td: TensorDictBase) -> torch.Tensor:
        x = _get(td, self.in_key)
        if x is None or x.shape[td.batch_dims:] != self.input_shape:
            x = check_input_shape(td, self.in_key, self.input_shape, type(self).__name__)  # raises
        if x.dtype != self._param_dtype:
            x = x.to(self._param_dtype)
        return x

    def _read_states(self, td: TensorDictBase) -> tuple[list, list, torch.Tensor]:
        batch = td.batch_size
        expected = self._full_state_shapes.get(batch)
        if expected is None:  # whole shapes per batch size: one Size comparison per key per call
            if len(self._full_state_shapes) > 64:
                self._full_state_shapes.clear()
            expected = self._full_state_shapes[batch] = [batch + self._state_shapes[k] for k in self.state_keys]
            expected.append(batch + (1,))  # is_init, as InitTracker writes it
        values = []
        for k, shape in zip(self.state_keys, expected):
            val = _get(td, k)
            if val is None:
                raise missing_state_error(type(self).__name__, k, self.state_keys)
            if val.shape != shape:
                nb = len(batch)
                raise bad_state_shape_error(type(self).__name__, k, val.shape[nb:], self._state_shapes[k])
            if val.dtype != self._param_dtype:
                raise TypeError(f"{type(self).__name__}: state {k!r} is {val.dtype}, the core computes in "
                                f"{self._param_dtype} (cast the state, or the core: core.to({val.dtype}))")
            values.append(val)
        is_init = _get(td, IS_INIT)
        if is_init is None:
            raise missing_state_error(type(self).__name__, IS_INIT, self.state_keys)
        if is_init.shape != expected[-1] and is_init.shape != batch:  # one flag per sample
            raise ValueError(f"{type(self).__name__}: '{IS_INIT}' has shape {tuple(is_init.shape)}, expected "
                             f"{tuple(expected[-1])} (one flag per sample, as InitTracker writes it)")
        if is_init.dtype != torch.bool:
            is_init = is_init.bool()
        if self.check_finite:
            self._check_finite(list(zip(self.state_keys, values)))
        v = self._views(values[0], "v")  # shapes checked above
        psi = self._views(values[1], "psi") if self._params.adaptive else [None] * len(self.synapses)
        return v, psi, is_init

    def _check_finite(self, named: list[tuple[NestedKey, torch.Tensor | None]]) -> None:
        for key, t in named:
            if t is not None and t.is_floating_point() and not bool(torch.isfinite(t).all()):
                raise ValueError(f"{type(self).__name__}: {key!r} holds a NaN or an infinity (check_finite=True)")

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        x = self._read_input(tensordict)
        if self.check_finite:
            self._check_finite([(self.in_key, x)])
        if not self.state_keys:
            batch = tensordict.batch_size
            out, _, _ = self._decide(x.reshape(batch.numel(), *self.input_shape), [None] * len(self.synapses),
                                     [None] * len(self.synapses), None)
            _set(tensordict, self.out_key, out.reshape(*batch, *out.shape[1:]))
            return tensordict
        v, psi, is_init = self._read_states(tensordict)
        if self.recurrent_mode:
            return self._forward_sequence(tensordict, x, v, psi, is_init)
        return self._forward_step(tensordict, x, v, psi, is_init)

    def _forward_step(self, td, x, v, psi, is_init) -> TensorDictBase:
        return self._decide_all(td, x, v, psi, is_init, detach_next=False)

    def _decide_all(self, td, x, v, psi, init, detach_next: bool) -> TensorDictBase:
        """One decision for every sample of ``td`` (any batch shape; flattened to ``[N]`` and back)."""
        batch = td.batch_size
        nb = len(batch)
        if nb != 1:
            n = batch.numel()
            x = x.reshape(n, *self.input_shape)
            v = [None if t is None else t.reshape(n, *t.shape[nb:]) for t in v]
            psi = [None if t is None else t.reshape(n, *t.shape[nb:]) for t in psi]
            init = None if init is None else init.reshape(n)
        # one-batch-dim step: is_init stays [N, 1] (N flags in order), no reshapes
        out, v_next, psi_next = self._decide(x, v, psi, init)
        v_next = self._pack(v_next, 1)  # [N, sum_l |F_l|]
        psi_next = self._pack(psi_next, 1) if self.feature_key else None
        if nb != 1:
            out = out.reshape(*batch, *out.shape[1:])
            v_next = v_next.reshape(*batch, v_next.shape[-1])  # not -1: a batch may be empty
            psi_next = None if psi_next is None else psi_next.reshape(*batch, psi_next.shape[-1])
        if detach_next:
            v_next, psi_next = v_next.detach(), None if psi_next is None else psi_next.detach()
        _set(td, self.out_key, out)
        self._write_next(td, v_next, psi_next)
        return td

    def _forward_sequence(self, td, x, v, psi, is_init) -> TensorDictBase:
        if td.batch_dims == 0:
            raise ValueError(
                f"{type(self).__name__} in recurrent mode needs a time dimension (the last batch dim); "
                "got a tensordict with batch_size=[]"
            )
        batch = td.batch_size
        T = batch[-1]
        if T == 1:  # single transitions (the paper's replay): one step from the stored state (no reset
            # at is_init), no time loop; ("next", state) detached as below
            return self._decide_all(td, x, v, psi, None, detach_next=True)
        lead = math.prod(batch[:-1])

        def seq(t: torch.Tensor, feat: Sequence[int]) -> torch.Tensor:
            return t.reshape(lead, T, *feat)

        x = seq(x, self.input_shape)
        v = [seq(s, s.shape[len(batch):]) for s in v]
        psi = [None if p is None else seq(p, p.shape[len(batch):]) for p in psi]
        carry_v = [s[:, 0] for s in v]
        carry_psi = [None if p is None else p[:, 0] for p in psi]
        init = seq(is_init, ()).reshape(lead, T, 1).to(v[0].dtype) if T > 1 else None
        outs, vs, psis = [], [], []
        for t in range(T):
            if t > 0:  # restart from the stored state wherever a trajectory (or slice) starts
                m = init[:, t]
                carry_v = [torch.lerp(c, s[:, t], _bcast(m, c)) for c, s in zip(carry_v, v)]
                if self.adaptive:
                    carry_psi = [torch.lerp(c, p[:, t], _bcast(m, c)) for c, p in zip(carry_psi, psi)]
            out, carry_v, new_psi = self._decide(x[:, t], carry_v, carry_psi, None)
            if self.adaptive:
                carry_psi = new_psi
            outs.append(out)
            vs.append(carry_v)
            psis.append(new_psi)

        def over_time(steps: list[torch.Tensor]) -> torch.Tensor:  # [lead, T, ...] -> [*batch, ...]
            joined = steps[0].unsqueeze(1) if T == 1 else torch.stack(steps, 1)
            return joined.reshape(*batch, *joined.shape[2:])

        _set(td, self.out_key, over_time(outs))
        n = len(self.synapses)
        # ("next", state) leaves detached: DQNLoss feeds it to the target pass, whose value must stay a
        # constant (semi-gradient); the carry inside the loop above keeps the graph for BPTT.
        nb = len(batch)
        v_next = self._pack([over_time([step[i] for step in vs]) for i in range(n)], nb).detach()
        psi_next = (self._pack([over_time([step[i] for step in psis]) for i in range(n)], nb).detach()
                    if self.feature_key else None)
        self._write_next(td, v_next, psi_next)
        return td

    def _write_next(self, td: TensorDictBase, v_next: torch.Tensor, psi_next: torch.Tensor | None) -> None:
        """The packed next state (``[*B, sum_l |F_l|]`` each) into ``("next", key)``."""
        nxt = _get(td, "next")
        if nxt is None:
            td.set("next", td.empty())
            nxt = _get(td, "next")
        _set(nxt, self.membrane_key, v_next)
        if self.feature_key:
            _set(nxt, self.feature_key, psi_next)

    def extra_repr(self) -> str:
        return (f"layers={len(self.synapses)}, time_steps={self.time_steps}, carry={self.carry},\n"
                f"params={self._params},\nsurrogate={self.surrogate!r}, tau_per_channel={self.tau_per_channel},\n"
                f"backend={self._backend_repr()}, synapse_backend={self.synapse_backend!r},\n"
                f"state_keys={self.state_keys}")

    def __repr__(self) -> str:
        # TensorDictModuleBase's repr lists only submodules and keys; nn.Module's shows extra_repr too
        body = nn.Module.__repr__(self)
        return f"{body[:-1]}  in_keys={self.in_keys},\n  out_keys={self.out_keys}\n)"

    def _backend_repr(self) -> str:
        """The chosen backend and, for ``auto``, what it runs here (float32 CPU calls)."""
        if self.backend != "auto":
            return repr(self.backend)
        if self._kind is None:
            return "'auto' (reference: the surrogate has no kernel)"
        reason = _backend.unavailable_reason()
        if reason is not None:
            return f"'auto' (reference: the kernel is {reason})"
        path = "one-call stack" if self._one_call else "fused layer steps"
        return f"'auto' (fused kernel, {path}, for float32 CPU input)"


def _kernel_synapse(m: nn.Module, in_dims: int) -> nn.Module | None:
    """The ``nn.Linear`` or ``nn.Conv2d`` the one-call step runs for a synapse whose per-sample input
    has ``in_dims`` dims (for ``Sequential(Flatten(1), Linear)``, the Linear: the kernel flattens its
    input), or None where it cannot run it (another module, a Linear over the last of several dims, a
    conv with dilation, groups or another padding mode)."""
    if type(m) is nn.Linear:
        return m if in_dims == 1 else None
    if type(m) is nn.Conv2d:
        plain = (m.groups == 1 and m.dilation == (1, 1) and m.padding_mode == "zeros"
                 and not isinstance(m.padding, str))
        return m if plain else None
    if type(m) is nn.Sequential and len(m) == 2 and type(m[1]) is nn.Linear:
        f = m[0]
        if type(f) is nn.Flatten and f.start_dim == 1 and f.end_dim == -1:
            return m[1]
    return None


class _BiasOf:
    """The bias of a synapse read at call time (a functional call swaps the parameter objects)."""

    def __init__(self, module: nn.Module) -> None:
        self.module = module

    def get(self) -> torch.Tensor | None:
        return self.module.bias


def _synapse_biases(synapses: Sequence[nn.Module]) -> tuple:
    """Per synapse, the module holding its bias (``psi='synaptic'`` subtracts it); refused where a synapse
    has no ``bias`` attribute to read (a custom module: wrap it or pick another reading)."""
    out = []
    for i, m in enumerate(synapses):
        inner = m[-1] if type(m) is nn.Sequential and len(m) > 0 else m
        if not hasattr(inner, "bias"):
            raise ValueError(f"psi='synaptic' subtracts each synapse's bias, but synapse {i} "
                             f"({type(m).__name__}) has no .bias attribute; use psi='input' or 'current_bias'")
        out.append(_BiasOf(inner))
    return tuple(out)


def _bcast(m: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """Reshape a ``[N, 1]`` mask to broadcast against ``[N, *F]``."""
    return m.reshape(m.shape[0], *([1] * (like.dim() - 1)))
