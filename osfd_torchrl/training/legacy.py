"""Read a run written by an earlier version as the version that wrote it ran it.

Keys added since are filled with the value the older code used, never with today's default: a run
whose ``config.yaml`` predates ``model.psi`` compared the synaptic current with its bias
(``current_bias``) at ``cos_center = 0``, whatever the library's default reading is now.
"""

from __future__ import annotations

from omegaconf import DictConfig, open_dict

from ..spiking.lif import LEGACY_PSI

# key -> the value every run written before the key existed used: the osfd family's leak, and the
# spiking families' initialisation (PyTorch's own)
OSFD_KEYS_ADDED = {"psi": LEGACY_PSI, "cos_center": 0.0}
SPIKING_KEYS_ADDED = {"init": "default", "init_rate": 0.1}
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
