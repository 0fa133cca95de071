"""Read a run written by an earlier version as the version that wrote it ran it.

Keys added since are filled with the value the older code used, never with today's default: a run
whose ``config.yaml`` predates ``model.psi`` compared the synaptic current with its bias
(``current_bias``) at ``cos_center = 0``, whatever the library's default reading is now. Any other
model key the family takes must be in the file (``check_model_complete``): a missing one is refused,
not silently built with the code's default.
"""

from __future__ import annotations

from omegaconf import DictConfig, open_dict

from ..errors import ConfigError
from ..models.factory import FAMILY_OPTIONS
from ..models.firing_init import INIT_KEYS
from ..spiking.lif import LEGACY_PSI

# key -> the value every run written before the key existed used: the osfd family's leak, and the
# spiking families' initialisation (PyTorch's own)
OSFD_KEYS_ADDED = {"psi": LEGACY_PSI, "cos_center": 0.0}
SPIKING_KEYS_ADDED = {"init": "default", "init_rate": 0.1, "backend": "auto", "synapse_backend": "auto"}
_SPIKING = ("qann", "snn", "osfd_fixed", "osfd")


def upgrade_run_config(cfg: DictConfig) -> DictConfig:
    """``cfg`` (a run's saved config, changed in place and returned) with the keys added since it was
    written set to what its code used."""
    model = cfg.get("model")
    if not isinstance(model, DictConfig) or model.get("family") not in _SPIKING:
        return cfg
    added = {**SPIKING_KEYS_ADDED, **(OSFD_KEYS_ADDED if model.get("family") == "osfd" else {})}
    with open_dict(model):
        for key, value in added.items():
            if key not in model:
                model[key] = value
    return cfg


def check_model_complete(cfg: DictConfig, path) -> None:
    """``ConfigError`` naming every ``model.*`` key the run's family takes that its config lacks (after
    ``upgrade_run_config``): building it would otherwise take the code's default, not the trained value."""
    model = cfg.get("model")
    family = model.get("family") if isinstance(model, DictConfig) else None
    if family not in FAMILY_OPTIONS:
        return  # validate_config names a bad family
    needed = {"family", "backbone", "hidden_sizes", *FAMILY_OPTIONS[family], *(INIT_KEYS if family in _SPIKING else ())}
    missing = sorted(needed - set(model))
    if missing:
        raise ConfigError(f"{path}: model.{', model.'.join(missing)} missing (model.family={family} takes "
                          f"{', '.join(sorted(needed - {'family'}))}; a run's config.yaml holds every one, so "
                          "that nothing is built with a default it did not train with)")
