"""The neuron: its math (``lif.py``, ``surrogate.py``), one layer's and one core's step (``layer.py``,
``stack.py``), and which implementation runs them (``backend.py``, the C++ kernel in ``csrc/``)."""

from .backend import BACKENDS, SYNAPSE_BACKENDS, set_event_synapses, set_fused, set_synapse_costs, synapse_costs
from .lif import LIFParameters, adaptive_tau, check_tau_range, lif_step, safe_cosine
from .surrogate import ATan, Sigmoid, atan_spike, get_surrogate, heaviside, sigmoid_spike

__all__ = [
    "ATan",
    "BACKENDS",
    "LIFParameters",
    "SYNAPSE_BACKENDS",
    "Sigmoid",
    "adaptive_tau",
    "atan_spike",
    "check_tau_range",
    "get_surrogate",
    "heaviside",
    "lif_step",
    "safe_cosine",
    "set_event_synapses",
    "set_fused",
    "set_synapse_costs",
    "sigmoid_spike",
    "synapse_costs",
]
