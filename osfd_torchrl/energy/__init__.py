"""Energy accounting: measured synaptic operations, the paper's 15%-firing figure, firing statistics."""

from .meter import ASSUMED_RATE, E_AC_PJ, E_MAC_PJ, EnergyMeter, dense_ops, spike_ops

__all__ = ["ASSUMED_RATE", "E_AC_PJ", "E_MAC_PJ", "EnergyMeter", "dense_ops", "spike_ops"]
