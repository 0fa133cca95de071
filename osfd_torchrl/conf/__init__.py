"""The package's Hydra configs (``config.yaml`` and the ``algo``, ``model``, ``env``, ``hydra/launcher``
and ``tuned`` groups), shipped inside the wheel: ``python -m osfd_torchrl.train`` reads them from here, and
``hydra.initialize_config_module("osfd_torchrl.conf")`` composes them in a notebook. Add configs of your own
with ``--config-dir DIR`` or ``hydra.searchpath=[file://DIR]``."""
