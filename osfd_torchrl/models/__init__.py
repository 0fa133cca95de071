"""Model families built from one backbone definition and one spiking core."""

from .backbones import BACKBONES, make_synapses
from .factory import FAMILIES, FAMILY_OPTIONS, make_model
from .feedforward import FeedForward

__all__ = ["BACKBONES", "FAMILIES", "FAMILY_OPTIONS", "FeedForward", "make_model", "make_synapses"]
