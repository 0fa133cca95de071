"""Run an exported graph step by step from the file alone: NIR's forward-Euler step, the reset its neuron
nodes ask for, and the graph's decision protocol (docs/design.md §7).

``GraphRunner`` reads nothing from the policy that wrote the graph. It is what the frozen-tau agreement
of an adaptive policy is measured with (``freeze.py``), and a third, dependency-free reader beside
snnTorch and Norse (``readers.py``).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from ..errors import ConfigError
from .mapping import DEFAULT_DT, chain, discrete_step


def _tensor(a, dtype) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a), dtype=dtype)


def torch_flatten_dims(start_dim: int, end_dim: int) -> tuple[int, int]:
    """NIR counts a Flatten's dims without the batch dim, torch with it: shift the non-negative ones by one."""
    return (start_dim + 1 if start_dim >= 0 else start_dim), (end_dim + 1 if end_dim >= 0 else end_dim)


class DecisionProtocol:
    """A graph's decision over a per-step ``step(x)``: ``metadata["time_steps"]`` steps on the same
    input, the outputs averaged, from a fresh state (``reset()``) where ``metadata["reset_every_decision"]``.
    ``GraphRunner`` and every reader adapter run decisions this one way."""

    def _read_protocol(self, meta) -> None:
        self.time_steps = int(meta.get("time_steps", 1))
        self.reset_every_decision = bool(meta.get("reset_every_decision", False))

    def reset(self) -> None:
        raise NotImplementedError

    def step(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def decide(self, x: torch.Tensor) -> torch.Tensor:
        """One decision (the graph's protocol): the output, e.g. the Q-values ``[N, A]``."""
        if self.reset_every_decision:
            self.reset()
        acc = None
        for _ in range(self.time_steps):
            out = self.step(x)
            acc = out if acc is None else acc + out
        return acc if self.time_steps == 1 else acc / self.time_steps


class GraphRunner(DecisionProtocol):
    """One decision at a time on a batch ``[N, *input]``; the neuron state is kept between calls.

    Per neuron node (``CubaLIF`` or ``LIF``): ``I_t = syn_keep * I_{t-1} + syn_gain * x_t``,
    ``v = leak * v_{t-1} + gain * I_t + v_leak * (dt / tau_mem)`` (one Euler step of length ``dt``, the
    graph's ``metadata["dt"]``), spike where ``v > v_threshold``, then the node's ``metadata["reset"]``:
    ``"subtract"`` (``v - v_threshold * z``) or NIR's own reset to ``v_reset``.
    A decision is ``metadata["time_steps"]`` steps on the same input, the outputs averaged, from a zero state
    when ``metadata["reset_every_decision"]``.
    """

    def __init__(self, graph, dtype: torch.dtype = torch.float32) -> None:
        meta = graph.metadata
        self.dt = float(meta.get("dt", DEFAULT_DT))
        self._read_protocol(meta)
        self.dtype = dtype
        self.ops: list[tuple] = []
        self.neurons: list[str] = []
        for name in chain(graph):
            node = graph.nodes[name]
            kind = type(node).__name__
            if kind in ("Input", "Output"):
                continue
            if kind in ("Affine", "Linear"):
                bias = _tensor(node.bias, dtype) if kind == "Affine" else None
                self.ops.append(("affine", name, _tensor(node.weight, dtype), bias))
            elif kind == "Conv2d":
                self.ops.append(("conv", name, _tensor(node.weight, dtype), _tensor(node.bias, dtype),
                                 tuple(int(s) for s in node.stride),
                                 node.padding if isinstance(node.padding, str) else tuple(int(p) for p in node.padding),
                                 tuple(int(d) for d in node.dilation), int(node.groups)))
            elif kind == "Flatten":
                self.ops.append(("flatten", name, *torch_flatten_dims(int(node.start_dim), int(node.end_dim))))
            elif kind in ("CubaLIF", "LIF"):
                syn_keep, syn_gain, leak, gain = discrete_step(node, self.dt)
                tau_mem = node.tau_mem if kind == "CubaLIF" else node.tau
                drift = np.asarray(node.v_leak, np.float64) * self.dt / np.asarray(tau_mem, np.float64)
                reset = str(node.metadata.get("reset", "value"))
                if reset not in ("subtract", "value"):
                    raise ConfigError(f"node {name!r}: reset {reset!r} is neither 'subtract' nor NIR's 'value'")
                self.ops.append(("neuron", name, *(_tensor(a, dtype) for a in (syn_keep, syn_gain, leak, gain, drift)),
                                 _tensor(node.v_threshold, dtype), _tensor(node.v_reset, dtype), reset,
                                 kind == "CubaLIF"))
                self.neurons.append(name)
            else:
                raise ConfigError(f"node {name!r} is a {kind}: GraphRunner runs Affine, Linear, Conv2d, Flatten, "
                                  f"CubaLIF and LIF nodes")
        self.state: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}
        self.membranes: dict[str, torch.Tensor] = {}  # each neuron's v after the last step
        self.spikes: dict[str, torch.Tensor] = {}  # ... its spikes
        self.margins: dict[str, torch.Tensor] = {}  # ... and its smallest |v - v_threshold| before the reset

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Zero the state (episode start): all of it, or the samples where ``mask`` (bool ``[N]``) is set."""
        if mask is None:
            self.state = {}
            return
        keep = (~mask.reshape(-1)).to(self.dtype)
        for name, (i, v) in self.state.items():
            k = keep.reshape(-1, *[1] * (v.dim() - 1))
            self.state[name] = (i * k, v * k)

    @torch.no_grad()
    def step(self, x: torch.Tensor) -> torch.Tensor:
        """One simulation step (not a whole decision); ``self.membranes`` holds each neuron's ``v`` after it."""
        h = x.to(self.dtype)
        for op in self.ops:
            kind = op[0]
            if kind == "affine":
                _, _, w, b = op
                h = F.linear(h, w, b)
            elif kind == "conv":
                _, _, w, b, stride, padding, dilation, groups = op
                h = F.conv2d(h, w, b, stride, padding, dilation, groups)
            elif kind == "flatten":
                h = h.flatten(op[2], op[3])
            else:
                _, name, syn_keep, syn_gain, leak, gain, drift, thr, v_reset, reset, cuba = op
                i_prev, v_prev = self.state.get(name, (None, None))
                if i_prev is None or i_prev.shape != h.shape:
                    i_prev, v_prev = torch.zeros_like(h), torch.zeros_like(h)
                i = syn_keep * i_prev + syn_gain * h if cuba else h
                v = leak * v_prev + gain * i + drift
                z = (v > thr).to(self.dtype)
                self.margins[name] = (v - thr).abs().amin()
                v = v - thr * z if reset == "subtract" else torch.where(z.bool(), v_reset.expand_as(v), v)
                self.state[name] = (i, v)
                self.membranes[name], self.spikes[name] = v, z
                h = z
        return h
