"""The optional parts of the package and the extra that installs each (``pyproject.toml``).

The core (``torch``, ``torchrl``, ``tensordict``, ``hydra-core``, ``gymnasium``, ...) builds every model
family and trains on Pac-Man and gym ids; the MuJoCo mazes, the MiniWorld levels, reports, videos, cluster
launchers and NIR export each need an extra. ``require_extra`` stops a feature whose extra is missing with
one line that names what to install, before anything is built.
"""

from __future__ import annotations

import importlib.util

# extra -> (the modules it provides, what they are for)
EXTRAS: dict[str, tuple[tuple[str, ...], str]] = {
    "maze": (("mujoco", "gymnasium_robotics"), "the MuJoCo point-maze envs"),
    "dmlab": (("miniworld", "pyglet"), "the MiniWorld stand-ins for DeepMind Lab"),
    "report": (("matplotlib", "rliable", "scipy"), "reports and plots"),
    "video": (("imageio",), "episode videos"),
    "cluster": (("hydra_plugins.hydra_submitit_launcher", "hydra_plugins.hydra_joblib_launcher"),
                "the Slurm and joblib launchers"),
    "nir": (("nir", "nirtorch"), "NIR export"),
}


class MissingExtra(ImportError):
    """A feature was asked for whose optional dependencies are not installed; the message names the extra."""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package missing, or a module without a spec
        return False


def missing_modules(extra: str) -> list[str]:
    """The modules of ``extra`` that are not installed here."""
    return [m for m in EXTRAS[extra][0] if not _installed(m)]


def require_extra(extra: str, feature: str | None = None, only: tuple[str, ...] | None = None) -> None:
    """Raise ``MissingExtra`` (one line: the feature, the missing modules, the pip command) unless every
    module of ``extra`` (or of ``only``, the ones ``feature`` uses) is installed."""
    missing = [m for m in missing_modules(extra) if only is None or m in only]
    if missing:
        what = feature or EXTRAS[extra][1]
        raise MissingExtra(f"{what}: {', '.join(missing)} not installed (pip install 'osfd_torchrl[{extra}]')")
