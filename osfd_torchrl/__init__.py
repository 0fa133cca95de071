"""osfd_torchrl: One-Spike Firing Decision spiking RL as TorchRL components."""

from .models import FAMILIES, make_model
from .modules import LIFCore
from .spiking import adaptive_tau, lif_step

__version__ = "0.1.0"
__all__ = ["FAMILIES", "LIFCore", "adaptive_tau", "lif_step", "make_model"]
