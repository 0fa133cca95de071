"""Synaptic operations and energy of a policy, counted from its real activity (paper sec. 6.2, app. C.2).

``EnergyMeter(model)`` attaches forward hooks to every synaptic layer (``nn.Linear``, ``nn.Conv2d``,
``nn.LSTM``) and counts, per call:

- a layer fed analog values (the observation, ReLU activations, an LSTM): MACs, its dense fan-out
  sum (linear: in x out; conv: k^2 * H_o * W_o * C_o * C_i; LSTM: 4 * H * (I + H) per step);
- a layer fed spikes (every LIF layer after the first, and the read-out): ACs = the fan-out of each
  spike actually emitted (linear: spikes x out; conv: border-exact, by convolving the spike map with
  an all-ones kernel), summed over the simulation steps of a decision.

Energy = 4.6 pJ x MACs + 0.9 pJ x ACs. The paper's simplified figure assumes a 15% firing rate in
every layer of a spiking model (``energy_15pct``). Per LIF layer the meter also keeps the firing
rate, the share of neurons that never fired ("mortality") and a sample of membrane potentials.
It changes no code path: remove the hooks (``close()`` or leave the ``with`` block) and the model
is as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from ..modules.diagnostics import find_cores
from ..modules.lif_core import LIFCore

E_MAC_PJ = 4.6
E_AC_PJ = 0.9
ASSUMED_RATE = 0.15


def dense_ops(layer: nn.Module, x: torch.Tensor, out: torch.Tensor) -> float:
    """Dense synaptic operations of one call, for the whole batch."""
    if isinstance(layer, nn.Linear):
        return float(x.numel() // x.shape[-1] * layer.in_features * layer.out_features)
    if isinstance(layer, nn.Conv2d):
        k = math.prod(layer.kernel_size)
        n, c_o, h_o, w_o = out.shape
        return float(n * k * h_o * w_o * c_o * layer.in_channels // layer.groups)
    if isinstance(layer, nn.LSTM):
        steps = x.numel() // x.shape[-1]
        h, i = layer.hidden_size, layer.input_size
        return float(steps * 4 * h * (i + h) * layer.num_layers)
    raise TypeError(f"no operation count for {type(layer).__name__}")


def spike_ops(layer: nn.Module, x: torch.Tensor) -> float:
    """ACs of one call: the fan-out of every input spike (``x`` may be a spike average, it is linear)."""
    if isinstance(layer, nn.Linear):
        return float(x.sum()) * layer.out_features
    if isinstance(layer, nn.Conv2d):
        ones = torch.ones(layer.out_channels, layer.in_channels // layer.groups, *layer.kernel_size, device=x.device)
        return float(F.conv2d(x.float(), ones, None, layer.stride, layer.padding, layer.dilation, layer.groups).sum())
    raise TypeError(f"no spike count for {type(layer).__name__}")


@dataclass
class LayerCount:
    name: str
    spiking_input: bool
    macs: float = 0.0
    acs: float = 0.0
    dense: float = 0.0  # what the layer would cost as MACs (for the 15% assumption)


@dataclass
class NeuronStats:
    spikes: torch.Tensor | None = None  # per-neuron spike counts
    steps: int = 0  # samples x simulation steps seen
    membranes: list[torch.Tensor] = field(default_factory=list)


class EnergyMeter:
    """Count MACs/ACs and firing statistics of ``model`` while it runs (see the module docstring).

    Args:
        model: any model of ``osfd_torchrl.models`` (or a module containing one).
        membrane_samples: membrane values kept per LIF layer (for distribution plots).
    """

    def __init__(self, model: nn.Module, membrane_samples: int = 10_000) -> None:
        self.model = model
        self.membrane_samples = membrane_samples
        self.layers: list[LayerCount] = []
        self.neurons: dict[str, NeuronStats] = {}
        self.decisions = 0
        self.time_steps = 1
        self._hooks: list = []
        self._attach()

    # ------------------------------------------------------------------ hooks
    def _attach(self) -> None:
        # layers fed by LIF layer i of a core: its synapse i+1, or the read-out after the last one
        spike_fed: dict[int, tuple[str, NeuronStats, int]] = {}
        for c_idx, core in enumerate(find_cores(self.model)):
            self.time_steps = core.time_steps
            names = [f"core{c_idx}.lif{i}" for i in range(len(core.synapses))]
            for name in names:
                self.neurons[name] = NeuronStats()
            consumers = [*core.synapses[1:], core.readout]
            for i, consumer in enumerate(consumers):
                # the read-out of a T-step SNN sees the spikes averaged over the T steps: scale back
                scale = core.time_steps if consumer is core.readout else 1
                for leaf in _leaves(consumer):
                    spike_fed[id(leaf)] = (f"core{c_idx}.{'readout' if consumer is core.readout else f'l{i + 1}'}",
                                           self.neurons[names[i]], scale)
            if core.membrane_key is not None:  # a carried membrane to sample
                self._hooks.append(core.register_forward_hook(self._membrane_hook(core, names)))
        first = True
        for name, mod in self.model.named_modules():
            if isinstance(mod, (nn.Linear, nn.Conv2d, nn.LSTM)):
                label, stats, scale = spike_fed.get(id(mod), (name, None, 1))
                count = LayerCount(label, stats is not None)
                self.layers.append(count)
                self._hooks.append(mod.register_forward_hook(self._count_hook(count, stats, scale, first)))
                first = False

    def _count_hook(self, count: LayerCount, stats: NeuronStats | None, scale: int, first: bool):
        def hook(mod, args, out):
            x = args[0]
            if isinstance(mod, nn.LSTM):
                out = out[0]
            if first:  # the first layer runs once per decision
                feat = x.shape[-3:] if isinstance(mod, nn.Conv2d) else x.shape[-1:]
                self.decisions += x.numel() // math.prod(feat)
            dense = dense_ops(mod, x, out)
            if stats is None:  # analog input: multiply-accumulates
                count.macs += dense
                count.dense += dense
                return
            count.acs += spike_ops(mod, x) * scale  # spike input: one accumulate per spike and target
            count.dense += dense * scale
            per_neuron = (x.detach() * scale).sum(0)
            stats.spikes = per_neuron if stats.spikes is None else stats.spikes + per_neuron
            stats.steps += x.shape[0] * scale

        return hook

    def _membrane_hook(self, core: LIFCore, names: list[str]):
        def hook(mod, args, out):
            td = out
            for v, name in zip(core.layer_views(td.get(("next", core.membrane_key)), "v"), names):
                stats = self.neurons[name]
                have = sum(m.numel() for m in stats.membranes)
                if have < self.membrane_samples:
                    v = v.detach().flatten()
                    stats.membranes.append(v[: self.membrane_samples - have].to("cpu", copy=True))

        return hook

    def close(self) -> None:
        for h in self._hooks:
            h.remove()
        self._hooks.clear()

    def __enter__(self) -> EnergyMeter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ results
    def summary(self) -> dict:
        """Totals, per-decision figures (operations, energy in pJ and uJ) and per-layer statistics."""
        n = max(self.decisions, 1)
        macs = sum(layer.macs for layer in self.layers)
        acs = sum(layer.acs for layer in self.layers)
        spiking = any(layer.spiking_input for layer in self.layers)
        dense = sum(layer.dense for layer in self.layers)
        energy = E_MAC_PJ * macs + E_AC_PJ * acs
        if spiking:  # the paper's simplification: every layer, every one of the T steps, at 15 % firing
            first = self.layers[0].dense  # the input current is computed once per decision here
            assumed = ASSUMED_RATE * E_AC_PJ * (dense - first + first * self.time_steps)
        else:
            assumed = E_MAC_PJ * dense
        layers = {layer.name: {"macs_per_decision": layer.macs / n, "acs_per_decision": layer.acs / n,
                               "spiking_input": layer.spiking_input} for layer in self.layers}
        neurons = {}
        for name, st in self.neurons.items():
            if st.spikes is None:
                continue
            neurons[name] = {"firing_rate": float(st.spikes.sum() / (st.steps * st.spikes.numel())),
                             "mortality": float((st.spikes == 0).float().mean()),
                             "neurons": int(st.spikes.numel())}
        return {"decisions": self.decisions, "macs_per_decision": macs / n, "acs_per_decision": acs / n,
                "energy_pj_per_decision": energy / n, "energy_uj_per_decision": energy / n * 1e-6,
                "energy_15pct_pj_per_decision": assumed / n, "layers": layers, "neurons": neurons}

    def membranes(self) -> dict[str, torch.Tensor]:
        """Sampled membrane potentials per LIF layer (CPU tensors, whatever device the model runs on)."""
        return {k: torch.cat(v.membranes) for k, v in self.neurons.items() if v.membranes}


def _leaves(module: nn.Module | None) -> list[nn.Module]:
    if module is None:
        return []
    return [m for m in module.modules() if isinstance(m, (nn.Linear, nn.Conv2d, nn.LSTM))]
