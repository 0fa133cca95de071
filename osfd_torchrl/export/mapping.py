"""A spiking core as a NIR graph (docs/design.md §7): synapses, LIF layers, the read-out, the step protocol.

Our neuron (docs/design.md §1, ``spiking/lif.py``) is discrete: ``u_t = tau * v_{t-1} + c_t``, a spike
where ``u_t > theta`` (strict), ``v_t = u_t - theta * s_t`` (soft reset). NIR's neurons are ODEs; one
forward-Euler step of length ``dt`` of NIR's ``CubaLIF`` (or ``LIF``) is our step exactly when

    tau_syn = dt                   (CubaLIF only: I_t = w_in * x_t, the synapse forgets in one step)
    tau_mem = dt / (1 - tau)       (the leak: 1 - dt / tau_mem = tau)
    r       = 1 / (1 - tau)        (the input gain: dt * r / tau_mem = 1)
    v_leak  = 0,  v_threshold = theta,  w_in = 1,  v_reset = 0 (unused: see below)

Only ``dt / tau_mem`` enters a step, so the time unit is free; ``dt`` is recorded in the graph's metadata
(default 1e-4, the step snnTorch 1.0 hard-codes; ``dt=1`` gives the unit-step values). NIR 1.0.8 resets a
neuron to ``v_reset`` (and its threshold is strict, like ours); it has no reset by subtraction, so every
neuron node says ``metadata["reset"] = "subtract"`` and the readers must honour it
(``osfd_torchrl.export.readers``). A leak that changes every step (eq. 15) has no NIR node at all:
``osfd`` exports only with a frozen tau per layer (``freeze.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from ..errors import ConfigError

DEFAULT_DT = 1e-4
NEURON_NODES = ("cubalif", "lif")
FORMAT = "osfd_torchrl.nir/1"  # the metadata layout below; bump when it changes


def import_nir():
    """``nir``, or a one-line ``ConfigError`` naming the extra to install."""
    from ..extras import MissingExtra, require_extra

    try:
        require_extra("nir", "NIR export", only=("nir",))
    except MissingExtra as err:
        raise ConfigError(str(err)) from None
    import nir

    return nir


def neuron_constants(tau: float, dt: float = DEFAULT_DT) -> dict[str, float]:
    """The NIR constants of one discrete leak ``tau`` in [0, 1) at step ``dt`` (module docstring)."""
    if not 0.0 <= tau < 1.0:
        raise ConfigError(f"tau={tau}: NIR's LIF needs 0 <= tau < 1 (tau = 1, no leak, would be tau_mem = inf)")
    if not dt > 0:
        raise ConfigError(f"dt={dt}: the time step must be > 0")
    return {"tau_syn": dt, "tau_mem": dt / (1.0 - tau), "r": 1.0 / (1.0 - tau)}


def discrete_step(node, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A NIR ``CubaLIF`` / ``LIF`` node's forward-Euler step of length ``dt`` as
    ``I_t = syn_keep * I_{t-1} + syn_gain * x_t``, ``v_t = leak * v_{t-1} + gain * I_t (+ v_leak * dt/tau_mem)``:
    returns ``(syn_keep, syn_gain, leak, gain)`` (for ``LIF``: ``I_t = x_t``). The inverse of the mapping above."""
    nir = import_nir()
    if isinstance(node, nir.CubaLIF):
        k_syn = dt / np.asarray(node.tau_syn, np.float64)
        syn_keep, syn_gain = 1.0 - k_syn, k_syn * np.asarray(node.w_in, np.float64)
        k = dt / np.asarray(node.tau_mem, np.float64)
    elif isinstance(node, nir.LIF):
        k = dt / np.asarray(node.tau, np.float64)
        syn_keep, syn_gain = np.zeros_like(k), np.ones_like(k)
    else:
        raise ConfigError(f"{type(node).__name__} is not a neuron node this package reads (CubaLIF, LIF)")
    return syn_keep, syn_gain, 1.0 - k, k * np.asarray(node.r, np.float64)


def neuron_node(shape: Sequence[int], tau: float, threshold: float, dt: float = DEFAULT_DT,
                kind: str = "cubalif"):
    """One LIF layer of per-sample ``shape`` as a NIR ``CubaLIF`` (default) or ``LIF`` node, reset by subtraction."""
    nir = import_nir()
    if kind not in NEURON_NODES:
        raise ConfigError(f"neuron={kind!r}: expected one of {', '.join(NEURON_NODES)}")
    c = neuron_constants(tau, dt)
    shape = tuple(int(s) for s in shape)

    def full(value: float) -> np.ndarray:
        return np.full(shape, value, dtype=np.float64)

    meta = {"reset": "subtract", "threshold": "strict", "dt": float(dt), "tau_discrete": float(tau)}
    if kind == "lif":
        return nir.LIF(tau=full(c["tau_mem"]), r=full(c["r"]), v_leak=full(0.0), v_threshold=full(threshold),
                       v_reset=full(0.0), metadata=meta)
    return nir.CubaLIF(tau_syn=full(c["tau_syn"]), tau_mem=full(c["tau_mem"]), r=full(c["r"]), v_leak=full(0.0),
                       v_threshold=full(threshold), v_reset=full(0.0), w_in=1.0, metadata=meta)


def _array(t: torch.Tensor) -> np.ndarray:
    return t.detach().to("cpu", torch.float32).numpy().copy()


def _affine(lin: nn.Linear):
    nir = import_nir()
    if lin.bias is None:
        return nir.Linear(weight=_array(lin.weight))
    return nir.Affine(weight=_array(lin.weight), bias=_array(lin.bias))


def synapse_nodes(module: nn.Module, in_shape: Sequence[int], index: int) -> list[tuple[str, Any]]:
    """``[(name, node), ...]`` for one synapse of a core taking per-sample ``in_shape``."""
    nir = import_nir()
    in_shape = tuple(int(s) for s in in_shape)
    if type(module) is nn.Linear:
        if len(in_shape) != 1:
            raise ConfigError(f"synapse {index} is a Linear on input {list(in_shape)}: expected a flat input")
        return [(f"syn{index}", _affine(module))]
    if type(module) is nn.Sequential and len(module) == 2 and type(module[0]) is nn.Flatten \
            and type(module[1]) is nn.Linear:
        f = module[0]
        if f.start_dim != 1 or f.end_dim != -1:
            raise ConfigError(f"synapse {index}: only Flatten(1, -1) (all but the batch dim) is exported, got "
                              f"Flatten({f.start_dim}, {f.end_dim})")
        # NIR counts dims without the batch: [C, H, W] -> [CHW] is start_dim=0
        flat = nir.Flatten(input_type={"input": np.array(in_shape)}, start_dim=0, end_dim=-1)
        return [(f"flatten{index}", flat), (f"syn{index}", _affine(module[1]))]
    if type(module) is nn.Conv2d:
        if module.padding_mode != "zeros" or isinstance(module.padding, str):
            raise ConfigError(f"synapse {index}: Conv2d(padding={module.padding!r}, padding_mode="
                              f"{module.padding_mode!r}) is not exported (integer zero padding only)")
        if len(in_shape) != 3:
            raise ConfigError(f"synapse {index} is a Conv2d on input {list(in_shape)}: expected [C, H, W]")
        bias = module.bias if module.bias is not None else torch.zeros(module.out_channels)
        node = nir.Conv2d(input_shape=in_shape[1:], weight=_array(module.weight), stride=tuple(module.stride),
                          padding=tuple(module.padding), dilation=tuple(module.dilation), groups=module.groups,
                          bias=_array(bias))
        return [(f"syn{index}", node)]
    raise ConfigError(f"synapse {index} is a {type(module).__name__}: NIR export takes Linear, "
                      f"Sequential(Flatten(1), Linear) and Conv2d synapses")


def core_family(core) -> str:
    """The model family a ``LIFCore`` is a configuration of (``models/factory.py``)."""
    if core.adaptive:
        return "osfd"
    if not core.carry:
        return "qann" if core.time_steps == 1 and core.tau == 0.0 else "snn"
    return "osfd_fixed"


def core_to_nir(core, *, taus: Sequence[float] | None = None, dt: float = DEFAULT_DT, neuron: str = "cubalif",
                metadata: dict | None = None):
    """The ``NIRGraph`` of a ``LIFCore``: ``input -> [flatten] -> syn0 -> lif0 -> ... -> readout -> output``.

    Args:
        core: the ``LIFCore``; an adaptive one needs ``taus``.
        taus: one fixed leak per LIF layer (a frozen adaptive leak); default the core's own ``tau``.
        dt: the Euler step the graph is written for (only ``dt / tau_mem`` matters; metadata ``dt``).
        neuron: ``"cubalif"`` (a CubaLIF with an instantaneous synapse: Norse reads its reset as asked) or
            ``"lif"`` (NIR's plain LIF; same step in NIR's semantics).
        metadata: extra graph metadata (merged in).
    """
    nir = import_nir()
    n = len(core.synapses)
    family = core_family(core)
    if taus is None:
        if core.adaptive:
            raise ConfigError("the adaptive leak (paper eq. 15) has no NIR primitive: pass one frozen tau per layer")
        # without carry and with one step per decision the membrane starts every decision at 0, so the leak
        # never acts: tau 0 makes that explicit (the graph is stateless in any reader)
        taus = [0.0 if (not core.carry and core.time_steps == 1) else core.tau] * n
    taus = [float(t) for t in taus]
    if len(taus) != n:
        raise ConfigError(f"taus: {len(taus)} values for {n} LIF layers")
    for i, t in enumerate(taus):
        if not 0.0 <= t < 1.0:
            raise ConfigError(f"layer {i}: tau={t}: NIR's LIF needs 0 <= tau < 1 (tau = 1, a leak-free "
                              f"neuron, would need tau_mem = inf)")
    nodes: dict[str, Any] = {"input": nir.Input(input_type=np.array(core.input_shape, dtype=np.int64))}
    order = ["input"]
    in_shape = tuple(core.input_shape)
    for i, syn in enumerate(core.synapses):
        for name, node in synapse_nodes(syn, in_shape, i):
            nodes[name] = node
            order.append(name)
        shape = tuple(core.layer_shapes[i])
        nodes[f"lif{i}"] = neuron_node(shape, taus[i], core.threshold, dt, neuron)
        order.append(f"lif{i}")
        in_shape = shape
    readout = core.readout
    if readout is not None:
        if type(readout) is not nn.Linear:
            raise ConfigError(f"the read-out is a {type(readout).__name__}: NIR export takes a Linear read-out")
        if len(in_shape) != 1:
            flat = nir.Flatten(input_type={"input": np.array(in_shape)}, start_dim=0, end_dim=-1)
            nodes["flatten_readout"] = flat
            order.append("flatten_readout")
        nodes["readout"] = _affine(readout)
        order.append("readout")
        out_shape = (readout.out_features,)
    else:
        out_shape = in_shape
    nodes["output"] = nir.Output(output_type=np.array(out_shape, dtype=np.int64))
    order.append("output")
    edges = list(zip(order[:-1], order[1:]))
    meta = {
        "format": FORMAT,
        "producer": "osfd_torchrl",
        "family": family,
        "exact": True,
        "dt": float(dt),
        "neuron": neuron,
        "reset": "subtract",
        "threshold": "strict",
        "threshold_value": float(core.threshold),
        "tau": np.array(taus, dtype=np.float64),
        "time_steps": int(core.time_steps),
        "reset_every_decision": not core.carry,
        "readout": "mean of the read-out over time_steps" if core.time_steps > 1 else "read-out of the spikes",
        "state": "zero at the start of every episode",
        "layers": int(n),
        "params": int(sum(math.prod(p.shape) for p in core.parameters())),
    }
    meta.update(metadata or {})
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata=meta)


def chain(graph) -> list[str]:
    """The node names of a single-chain graph from ``input`` to ``output`` (what ``core_to_nir`` writes)."""
    nxt: dict[str, str] = {}
    for src, dst in graph.edges:
        if src in nxt:
            raise ConfigError(f"node {src!r} has more than one successor: only chains are run here")
        nxt[src] = dst
    starts = [n for n, node in graph.nodes.items() if type(node).__name__ == "Input"]
    if len(starts) != 1:
        raise ConfigError(f"the graph has {len(starts)} Input nodes: expected one")
    order = [starts[0]]
    while order[-1] in nxt:
        order.append(nxt[order[-1]])
        if len(order) > len(graph.nodes):
            raise ConfigError("the graph has a cycle: only chains are run here")
    if type(graph.nodes[order[-1]]).__name__ != "Output":
        raise ConfigError(f"the chain ends at {order[-1]!r}, not at an Output node")
    return order


def neuron_names(graph) -> list[str]:
    """The neuron nodes of a chain, input to output."""
    return [n for n in chain(graph) if type(graph.nodes[n]).__name__ in ("CubaLIF", "LIF")]


def graph_differences(a, b) -> list[str]:
    """What differs between two NIR graphs (nodes, their fields and metadata, edges, graph metadata); [] if none."""
    out = []
    if set(a.nodes) != set(b.nodes):
        out.append(f"nodes {sorted(a.nodes)} != {sorted(b.nodes)}")
    if sorted(map(tuple, a.edges)) != sorted(map(tuple, b.edges)):
        out.append(f"edges {a.edges} != {b.edges}")
    for name in sorted(set(a.nodes) & set(b.nodes)):
        na, nb = a.nodes[name], b.nodes[name]
        if type(na) is not type(nb):
            out.append(f"{name}: {type(na).__name__} != {type(nb).__name__}")
            continue
        da, db = na.to_dict(), nb.to_dict()
        for key in sorted(set(da) | set(db)):
            if not _same(da.get(key), db.get(key)):
                out.append(f"{name}.{key} differs")
    if not _same(dict(a.metadata), dict(b.metadata)):
        out.append("graph metadata differs")
    return out


def _same(x, y) -> bool:
    if isinstance(x, dict) or isinstance(y, dict):
        if not (isinstance(x, dict) and isinstance(y, dict)) or set(x) != set(y):
            return False
        return all(_same(x[k], y[k]) for k in x)
    if isinstance(x, str) or isinstance(y, str):
        return isinstance(x, str) and isinstance(y, str) and x == y
    if x is None or y is None:
        return x is None and y is None
    try:
        ax, ay = np.asarray(x), np.asarray(y)
    except Exception:  # anything numpy cannot hold is compared as it is
        return x == y
    if ax.dtype == object or ay.dtype == object:
        return bool(np.all(ax == ay))
    return ax.dtype == ay.dtype and ax.shape == ay.shape and bool(np.array_equal(ax, ay))
