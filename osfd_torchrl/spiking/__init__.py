"""Functional neuron math: the LIF step, the adaptive leak and surrogate spike functions."""

from .lif import adaptive_tau, check_tau_range, lif_step, safe_cosine
from .surrogate import ATan, Sigmoid, atan_spike, get_surrogate, heaviside, sigmoid_spike

__all__ = [
    "ATan",
    "Sigmoid",
    "adaptive_tau",
    "atan_spike",
    "check_tau_range",
    "get_surrogate",
    "heaviside",
    "lif_step",
    "safe_cosine",
    "sigmoid_spike",
]
