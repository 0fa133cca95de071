"""TensorDict modules: the stateless spiking core (``LIFCore``), its input checks, firing diagnostics and
fast TensorDict access. The model families built on it (and the ANN wrapper) live in ``models/``."""

from .checks import check_input_shape
from .lif_core import IS_INIT, LIFCore

__all__ = ["IS_INIT", "LIFCore", "check_input_shape"]
