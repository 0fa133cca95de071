"""A finished (or checkpointed) run back as a policy and its env: ``load_policy``, ``load_env``.

Both read the run's own ``config.yaml`` (plain YAML, checked whole by ``validate_config``); the policy's
networks are built by the training's own builders (``training/learner.py``) and its weights come from
``checkpoint.pt`` through ``torch.load(..., weights_only=True)``: nothing in a run directory is
unpickled into code or imported, so a crafted file is refused, never run. A missing or malformed file
is one ``ConfigError`` line naming it.

    policy = load_policy("outputs/maze-u_shape/dqn-osfd/seed0-...")
    env = load_env(policy.run_dir)                       # the evaluation's env: the run's seed + 10000
    env.append_transform(get_primers_from_module(policy))  # the membranes the core carries
    data = env.rollout(1000, policy, break_when_any_done=True)

``load_env(run, seed=..., radius=2, max_steps=50)`` overrides env keys (as ``env.<key>=...`` would in
training); ``check_env_fits(policy, env)`` refuses an env whose observations the networks cannot take.

``load_policy(run, device="cuda")`` puts the networks on a device (default the CPU, whatever the run
trained on: the checkpoint loads onto the CPU first, so a run trained on cuda loads on a CPU-only
machine); a policy on another device than the tensordicts it is given moves them there and its
results back.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import torch
import yaml
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import ExplorationType, set_exploration_type

from ..errors import ConfigError
from .builders import build_env
from .checkpoint import (
    CHECKPOINT,
    FORMAT,
    CheckpointRefused,
    check_finite_weights,
    check_fits,
    check_identity,
    load_error_line,
    load_tensors,
)
from .evaluate import EVAL_SEED_OFFSET
from .learner import make_learner
from .legacy import check_model_complete, upgrade_run_config
from .validate import device_name, show, validate_config

CONFIG = "config.yaml"
_LABELS = {"maze": ("maze-{}", "task"), "pacman": ("pacman-{}", "layout"), "dmlab": ("dmlab-{}", "level"),
           "gym": ("gym-{}", "id")}


class LoadedPolicy(TensorDictModuleBase):
    """A trained policy, ready for ``env.rollout`` or a TorchRL collector: it acts without gradients and
    with its own exploration type (deterministic: greedy Q / the distribution's mode; else the run's
    final epsilon-greedy or a sample). The networks are ``policy.policy``, on ``device``; ``run_dir``,
    ``config``, ``frames`` (trained), ``observation_shape`` (what the networks take) describe where it
    comes from. Given a tensordict on another device (an env's, on the CPU), it acts on a copy on
    ``device`` and writes the results back into the tensordict given."""

    def __init__(self, policy: TensorDictModuleBase, *, deterministic: bool, run_dir: Path, config: DictConfig,
                 frames: int, observation_shape: torch.Size, device: torch.device | str = "cpu") -> None:
        super().__init__()
        self.policy = policy
        self.device = torch.device(device)
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)
        self.deterministic = bool(deterministic)
        self.exploration = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
        self.run_dir, self.config, self.frames = Path(run_dir), config, int(frames)
        self.observation_shape = torch.Size(observation_shape)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad(), set_exploration_type(self.exploration):
            source = _device_of(tensordict)
            if source is None or source == self.device:
                return self.policy(tensordict)
            return tensordict.update(self.policy(tensordict.to(self.device)).to(source))


def _device_of(td: TensorDictBase) -> torch.device | None:
    """``td.device``, or where it has none (a collector's carrier), the device of its first tensor."""
    if td.device is not None:
        return td.device
    first = next(iter(td.values(True, True)), None)
    return first.device if isinstance(first, torch.Tensor) else None


# ------------------------------------------------------------------ config
def read_config(run_dir: Path) -> DictConfig:
    """The run's ``config.yaml``, checked (``ConfigError`` naming the file otherwise)."""

    run_dir = Path(run_dir)
    path = run_dir / CONFIG
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir}: no such run directory")
    if not path.is_file():
        raise ConfigError(f"{path}: missing (not a run directory: training writes its config.yaml there)")
    try:
        cfg = OmegaConf.load(path)
    except Exception as err:  # noqa: BLE001 - yaml and omegaconf raise errors of many kinds
        raise ConfigError(f"{path}: not readable YAML ({str(err).strip().splitlines()[0]})") from None
    if not isinstance(cfg, DictConfig) or not {"algo", "model", "env", "seed"} <= set(cfg):
        raise ConfigError(f"{path}: not an osfd_torchrl run config (needs algo, model, env and seed)")
    upgrade_run_config(cfg)
    check_model_complete(cfg, path)
    try:
        validate_config(cfg, device_here=False)  # a run trained on cuda is read on a CPU-only machine too
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    return cfg


def _parse_value(value: Any) -> Any:
    """A command-line value as YAML reads it (``2``, ``null``, ``true``, ``[1, 2]``); other values as given."""
    if not isinstance(value, str):
        return value
    try:
        return yaml.safe_load(value) if value.strip() else value
    except yaml.YAMLError:
        return value


def apply_env_overrides(cfg: DictConfig, overrides: dict[str, Any]) -> DictConfig:
    """``cfg`` with ``env.<key>`` set from ``overrides`` (keys with or without ``env.``; a string value is
    read as YAML), checked like a training config; ``ConfigError("env.<key>=<value>: ...")`` otherwise."""

    if not overrides:
        return cfg
    cfg = cfg.copy()
    kind = cfg.env.kind
    pattern, field = _LABELS.get(kind, ("{}", None))
    derived = field is not None and cfg.env.get("label") == pattern.format(cfg.env.get(field))
    for raw_key, raw_value in overrides.items():
        key = str(raw_key).removeprefix("env.")
        top = key.split(".")[0]
        value = _parse_value(raw_value)
        if top == "kind":
            raise ConfigError(f"env.kind={show(value)}: cannot change (the policy was trained on env.kind={kind})")
        if top == "label" or top not in cfg.env:
            keys = ", ".join(sorted(k for k in cfg.env if k not in ("kind", "label")))
            raise ConfigError(f"env.{key}={show(value)}: not a key of this run's env to change (its keys: {keys})")
        if kind == "gym" and top == "id" and ":" in str(value):
            raise ConfigError(f"env.id={value}: a gymnasium id with a module prefix imports that module; "
                              "register the env and give its plain id")
        OmegaConf.update(cfg.env, key, value, merge=False)
    if derived:
        cfg.env.label = pattern.format(cfg.env[field])
    validate_config(cfg, device_here=False)
    return cfg


def _check_env_config(cfg: DictConfig, path: Path) -> None:
    if cfg.env.kind == "gym" and ":" in str(cfg.env.id):
        raise ConfigError(f"{path}: env.id={cfg.env.id}: a gymnasium id with a module prefix imports that module "
                          "(refused when loading a run)")


def _continuous(cfg: DictConfig) -> bool:
    return bool(cfg.algo.get("continuous", False))


def load_env(run_dir: str | Path, *, seed: int | None = None, num_envs: int = 1, **overrides: Any):
    """The TorchRL env the run trained on, as ``build_env`` makes it from the run's ``config.yaml``.

    ``seed``: default the run's final-evaluation seed (its seed + 10000), so that the default env plays
    the episodes of its ``eval.json``. ``overrides``: env keys to change (``radius=2``, ``max_steps=50``).
    """

    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    _check_env_config(cfg, run_dir / CONFIG)
    cfg = apply_env_overrides(cfg, overrides)
    seed = int(cfg.seed) + EVAL_SEED_OFFSET if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed={seed}: a non-negative integer")
    return build_env(cfg.env, seed, num_envs, _continuous(cfg))


# ------------------------------------------------------------------ checkpoint
def read_checkpoint(path: Path) -> dict:
    """``torch.load(path, weights_only=True)``; a file holding anything but tensors and plain values
    (a pickled object, code) is refused unread, and so is one of another format."""
    if not path.is_file():
        raise ConfigError(f"{path}: missing (the run has not written its first checkpoint yet)")
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive; anything else is not read at all
        raise ConfigError(f"{path}: not a readable checkpoint (not the zip archive torch.save writes), refused unread")
    try:
        state = load_tensors(path)
    except CheckpointRefused as err:
        if err.pickled:
            raise ConfigError(f"{path}: holds more than tensors and plain values, refused unread "
                              f"(torch.load weights_only=True: {err.why})") from None
        raise ConfigError(f"{path}: not a readable checkpoint ({err.why})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        got = state.get("format", "none") if isinstance(state, dict) else type(state).__name__
        raise ConfigError(f"{path}: checkpoint format {got}, this version reads format {FORMAT}")
    learner = state.get("learner")
    if not isinstance(learner, dict) or not isinstance(learner.get("loss"), dict):
        raise ConfigError(f"{path}: no learner weights (learner.loss) in the checkpoint")
    return state


def load_policy(run_dir: str | Path, *, deterministic: bool = True, device: str | None = None) -> LoadedPolicy:
    """The run's trained policy (see ``LoadedPolicy``), rebuilt from its ``config.yaml`` by the training's
    builders, with the weights of its ``checkpoint.pt``; its primer (the state keys the env must carry)
    is ``torchrl.modules.utils.get_primers_from_module(policy)``. ``device``: where the networks run,
    ``cpu`` (default, None), ``cuda``, ``cuda:N`` or ``auto`` (cuda where available), whatever device
    the run trained on; one that this machine lacks is a ``ConfigError``."""

    device = torch.device(device_name("cpu" if device is None else str(device)))
    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    _check_env_config(cfg, run_dir / CONFIG)
    state = read_checkpoint(run_dir / CHECKPOINT)
    check_identity(state, cfg, run_dir / CHECKPOINT, str(run_dir / CONFIG))
    check_finite_weights(state, run_dir / CHECKPOINT)
    probe = build_env(cfg.env, int(cfg.seed), 1, _continuous(cfg))
    try:
        obs_shape = probe.observation_spec["observation"].shape[probe.batch_dims:]
        learner = make_learner(cfg, probe, device=device)
    finally:
        probe.close()
    check_fits(learner.loss.state_dict(), state["learner"]["loss"], run_dir / CHECKPOINT, str(run_dir / CONFIG))
    try:
        learner.loss.load_state_dict(state["learner"]["loss"])
        if not deterministic and "explore" in state["learner"] and hasattr(learner, "explore"):
            learner.explore.load_state_dict(state["learner"]["explore"])  # the run's final epsilon
    except (RuntimeError, KeyError, ValueError, TypeError) as err:
        raise ConfigError(f"{run_dir / CHECKPOINT}: does not fit {run_dir / CONFIG} ({load_error_line(err)})") from None
    policy = learner.eval_policy if deterministic else learner.stochastic_policy
    frames = int(state.get("counters", {}).get("frames", 0))
    return LoadedPolicy(policy, deterministic=deterministic, run_dir=run_dir, config=cfg, frames=frames,
                        observation_shape=obs_shape, device=device)


def check_env_fits(policy: LoadedPolicy, env) -> None:
    """``ConfigError`` unless ``env``'s observations have the shape ``policy``'s networks were built for."""
    shape = env.observation_spec["observation"].shape[env.batch_dims:]
    if torch.Size(shape) != policy.observation_shape:
        raise ConfigError(f"the policy takes observations of shape {list(policy.observation_shape)}, this env gives "
                          f"{list(shape)} (an override such as env.radius changes the observation)")
