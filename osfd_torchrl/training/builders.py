"""Small factories from the Hydra config to envs and networks (no plugin framework)."""

from __future__ import annotations

import functools
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from ..envs import make_env
from ..envs.kinds import ENV_KINDS
from ..errors import ConfigError
from ..models import FAMILIES, make_model
from ..models.firing_init import INIT_KEYS
from .validate import device_name

MODEL_KEYS = ("family", "backbone", "hidden_sizes")


def env_kwargs(env_cfg: DictConfig, *, continuous: bool = False) -> tuple[str, dict[str, Any]]:
    """``(factory name, options)`` for ``envs.make_env``: the kind's record (``envs/kinds.py``) names the
    key that picks the env and the options passed on; ``env.options`` adds keyword arguments of one's own."""
    kind = ENV_KINDS.get(env_cfg.kind)
    if kind is None:
        raise ConfigError(f"env.kind must be one of {', '.join(ENV_KINDS)}, got {env_cfg.kind!r}")
    if continuous and kind.name != "maze":
        raise ConfigError(f"algo.continuous=true needs a maze env (PointMaze forces); env {env_cfg.label} has "
                          "discrete actions only")
    options = env_cfg.get("options", None)
    extra = OmegaConf.to_container(options, resolve=True) if options else {}
    opts = {o.key: env_cfg[o.key] for o in kind.options}
    if kind.name == "maze":
        opts["discrete"] = not continuous  # compass moves, or PointMaze's own continuous force
    return kind.factory_name(env_cfg[kind.pick]), {**opts, **extra}


def resolve_backbone(cfg: DictConfig) -> None:
    """``model.backbone=auto`` becomes the env's own choice (``env.backbone``; mlp where it names none)."""
    if cfg.model.get("backbone", "auto") == "auto":
        cfg.model.backbone = cfg.env.get("backbone", None) or "mlp"


def resolve_device(cfg: DictConfig) -> torch.device:
    """``cfg.device`` on this machine: ``auto`` is written back as the device it picks (``cuda`` where
    ``torch.cuda.is_available()``, else ``cpu``), so that the run's saved config records the device it
    used; ``cuda`` / ``cuda:N`` must exist here (``ConfigError`` otherwise, see ``validate.device_name``)."""
    name = device_name(cfg.get("device", "cpu"))
    if cfg.get("device", "cpu") != name:
        cfg.device = name
    return torch.device(name)


def build_env(env_cfg: DictConfig, seed: int, num_envs: int = 1, continuous: bool = False):
    name, opts = env_kwargs(env_cfg, continuous=continuous)
    return make_env(name, num_envs=num_envs, seed=seed, **opts)


def env_factory(env_cfg: DictConfig, seed: int, num_envs: int = 1, continuous: bool = False):
    """A picklable env constructor (for multi-process collectors)."""
    return functools.partial(build_env, env_cfg, seed, num_envs, continuous)


def build_model(model_cfg: DictConfig, obs_shape, num_outputs: int, **keys):
    cfg = OmegaConf.to_container(model_cfg, resolve=True)
    family = cfg.pop("family")
    if family not in FAMILIES:
        raise ConfigError(f"unknown model family {family!r}; valid: {', '.join(FAMILIES)}")
    backbone, hidden = cfg.pop("backbone"), cfg.pop("hidden_sizes")
    for key in INIT_KEYS:  # applied to the built network with observations (training/learner.py), not a family option
        cfg.pop(key, None)
    return make_model(family, obs_shape, num_outputs, backbone=backbone, hidden_sizes=hidden, **cfg, **keys)
