"""osfd_torchrl: One-Spike Firing Decision spiking RL as TorchRL components."""

from .models import FAMILIES, make_model
from .modules import LIFCore
from .spiking import adaptive_tau, lif_step

__version__ = "0.1.0"
__all__ = ["FAMILIES", "LIFCore", "adaptive_tau", "lif_step", "load_env", "load_policy", "make_model"]

_LAZY = {"load_policy": ".training.load", "load_env": ".training.load"}  # imported on first use (start-up time)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
