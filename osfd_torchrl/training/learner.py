"""The networks and the TorchRL learner a config describes (``make_learner``), and the observations a fresh
spiking network is initialised on (``init_observations``): what ``python -m osfd_torchrl.train`` trains and
``load_policy`` rebuilds, in one place."""

from __future__ import annotations

import random
import sys

import numpy as np
import torch
from omegaconf import DictConfig
from torchrl.data import Bounded, OneHot

from ..algorithms import make_ppo_learner, make_q_learner
from ..algorithms.learner import Learner
from ..errors import ConfigError
from ..models.firing_init import init_network
from ..modules import IS_INIT
from .builders import build_env, build_model, resolve_backbone, resolve_device

INIT_SEED_OFFSET = 30_000  # the env whose random-policy observations model.init reads: the run's seed + this
INIT_STEPS = 256


def init_observations(cfg: DictConfig) -> torch.Tensor | None:
    """``INIT_STEPS`` observations of a random policy on a fresh env (the run's seed + ``INIT_SEED_OFFSET``):
    what ``model.init=firing`` calibrates each spiking layer on, and the silent-layer check reads. None for
    a model without LIF layers. The global RNGs are put back, so the run trains as it would without them."""
    if cfg.model.family in ("ann", "drqn"):
        return None
    np_state, py_state = np.random.get_state(), random.getstate()
    with torch.random.fork_rng(devices=[]):
        env = build_env(cfg.env, cfg.seed + INIT_SEED_OFFSET, 1, bool(cfg.algo.get("continuous", False)))
        data = env.rollout(INIT_STEPS, break_when_any_done=False)
        obs = data["observation"].reshape(-1, *env.observation_spec["observation"].shape[env.batch_dims:])
        env.close()
    np.random.set_state(np_state)
    random.setstate(py_state)
    return obs.float()


def _init(cfg: DictConfig, net, observations: torch.Tensor | None, name: str):
    """``model.init`` on a freshly built network (a loaded or resumed one keeps its weights)."""
    if observations is not None:
        for line in init_network(net, observations, cfg.model.get("init", "default"),
                                 float(cfg.model.get("init_rate", 0.1)), name):
            print(f"warning: {line}", file=sys.stderr)
    return net


def make_learner(cfg: DictConfig, env, device: torch.device | str | None = None,
                 init_obs: torch.Tensor | None = None) -> Learner:
    """Networks and the TorchRL learner for ``cfg.algo`` on ``env``'s specs, on ``device`` (default
    ``cfg.device``: the networks, the target networks, the losses and the replay storage). ``init_obs``
    (``init_observations``): a fresh run's networks get ``model.init`` on them, and a warning per silent layer.

    The learner is a ``Learner`` (``algorithms/learner.py``): the training loop talks to no algorithm by name."""
    resolve_backbone(cfg)  # model.backbone=auto: the env's choice (train() resolves it before saving the config)
    device = resolve_device(cfg) if device is None else torch.device(device)
    check_finite = bool(cfg.get("check_finite", True))  # NaN/inf guard on batches, losses, gradient norms
    obs_shape = env.observation_spec["observation"].shape[env.batch_dims:]
    spec = env.action_spec_unbatched
    family = cfg.model.family
    if cfg.algo.name == "ppo":
        continuous = isinstance(spec, Bounded) and not isinstance(spec, OneHot)
        n_out = 2 * spec.shape[-1] if continuous else spec.shape[-1]
        actor = _init(cfg, build_model(cfg.model, obs_shape, n_out, out_key="params" if continuous else "logits",
                                       state_prefix="actor"), init_obs, "actor")
        critic = _init(cfg, build_model(cfg.model, obs_shape, 1, out_key="state_value", state_prefix="critic"),
                       init_obs, "critic")
        return make_ppo_learner(cfg.algo, actor, critic, spec, continuous, family, check_finite=check_finite,
                                device=device)
    if not isinstance(spec, OneHot):
        raise ConfigError(f"algo={cfg.algo.name} needs a discrete action space; env {cfg.env.label} has "
                          f"{type(spec).__name__} actions (use algo=ppo)")
    net = _init(cfg, build_model(cfg.model, obs_shape, spec.shape[-1]), init_obs, "Q-network")
    state_keys = [k for k in net.in_keys if k not in ("observation", IS_INIT)]  # LIF or LSTM state
    return make_q_learner(cfg.algo, net, spec, state_keys, family, check_finite=check_finite, device=device)
