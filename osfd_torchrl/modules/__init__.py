"""TensorDict modules: the stateless spiking core and the wrappers shared by every model family."""

from .checks import check_input_shape
from .lif_core import IS_INIT, LIFCore

__all__ = ["IS_INIT", "LIFCore", "check_input_shape"]
