"""One check of the whole training config, before anything is built or written.

``validate_config(cfg)`` reads every value a training run uses and raises ``ConfigError`` with
``<key>=<value>: <what is allowed>`` at the first bad one; ``python -m osfd_torchrl.train`` prints it
as ``error: ...`` and exits with status 2. The ranges are what the code supports (an interval of 0
where that means "never" is refused where it would mean "every frame", a buffer smaller than a
minibatch would never train, ...); what only the env can tell (a gym id's action space, an image
too small for a backbone) is still checked where the env is built.

``device`` is the one value that depends on the machine too: ``check_device`` reads its spelling,
``device_name`` also whether this machine has it (``validate_config(cfg)`` does both;
``validate_config(cfg, device_here=False)`` only the spelling, for reading a run trained elsewhere).
"""

from __future__ import annotations

import math
import re
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

from ..algorithms.ppo import minibatch_scheme
from ..algorithms.q_learning import replay_mode
from ..envs.kinds import ENV_KINDS
from ..errors import ConfigError
from ..extras import MissingExtra, require_extra
from ..models import FAMILIES
from ..models.backbones import BACKBONES
from ..models.factory import FAMILY_OPTIONS
from ..models.firing_init import INIT_CHOICES, INIT_KEYS
from ..spiking.backend import BACKENDS, SYNAPSE_BACKENDS
from ..spiking.lif import LIF_RANGES, PSI_READINGS
from ..spiking.surrogate import SURROGATES

Q_ALGOS = ("dqn", "ddqn", "sarsa")
ALGOS = (*Q_ALGOS, "ppo")
DEVICE_ALLOWED = "one of cpu, cuda, cuda:N (N: a GPU index), auto (cuda where available, else cpu)"
_CUDA_INDEX = re.compile(r"cuda:(0|[1-9][0-9]*)")
LOGGERS = ("csv", "tensorboard", "wandb")
LOSSES = ("l2", "l1", "smooth_l1")  # TorchRL's distance_loss
_ABSENT = object()


def show(value: Any) -> str:
    """A value as one would type it in an override: ``null``, ``true``, ``[32, 32]``, ``abc``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (DictConfig, ListConfig)):
        value = OmegaConf.to_container(value, resolve=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return str(value)


class _Reader:
    """Reads keys of ``cfg`` and raises ``ConfigError("<key>=<value>: <allowed>")`` for a bad value."""

    def __init__(self, cfg: DictConfig) -> None:
        self.cfg = cfg

    def get(self, key: str, optional: bool = False, allowed: str = "a value is required") -> Any:
        try:
            value = OmegaConf.select(self.cfg, key, default=_ABSENT, throw_on_missing=True)
        except MissingMandatoryValue:
            raise ConfigError(f"{key}=???: {allowed}") from None
        except OmegaConfBaseException as err:  # an interpolation that does not resolve
            raise ConfigError(f"{key}: {str(err).splitlines()[0]}") from None
        if value is _ABSENT:
            if optional:
                return _ABSENT
            raise ConfigError(f"{key}: missing from the config (is it a config of this version?)")
        return value

    @staticmethod
    def fail(key: str, value: Any, allowed: str) -> None:
        raise ConfigError(f"{key}={show(value)}: {allowed}")

    def integer(self, key: str, lo: int, hi: int | None = None, null: bool = False, optional: bool = False):
        value = self.get(key, optional)
        if value is _ABSENT or (null and value is None):
            return value
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= lo and (hi is None or value <= hi)
        if not ok:
            span = f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"
            if isinstance(value, float) and value.is_integer():
                span += f" (write {int(value)}: 1e5 and 5.0 are floats)"
            self.fail(key, value, f"null or {span}" if null else span)
        return value

    def number(self, key: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
               hi_open: bool = False, optional: bool = False) -> float:
        value = self.get(key, optional)
        if value is _ABSENT:
            return value
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        ok = ok and (lo is None or (value > lo if lo_open else value >= lo))
        ok = ok and (hi is None or (value < hi if hi_open else value <= hi))
        if not ok:
            if lo is not None and hi is not None:
                span = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            elif lo is not None:
                span = f"a number {'>' if lo_open else '>='} {lo:g}"
            else:
                span = "a finite number"
            self.fail(key, value, span)
        return value

    def choice(self, key: str, options) -> Any:
        allowed = "one of " + ", ".join(show(o) for o in options)
        value = self.get(key, allowed=allowed)
        if isinstance(value, bool) or value not in options:
            self.fail(key, value, allowed)
        return value

    def flag(self, key: str, optional: bool = False) -> Any:
        value = self.get(key, optional)
        if value is not _ABSENT and not isinstance(value, bool):
            self.fail(key, value, "true or false")
        return value


def check_device(value: Any, key: str = "device") -> str:
    """``value`` if it spells a device (``cpu``, ``cuda``, ``cuda:N``, ``auto``); else ``ConfigError``."""
    if isinstance(value, str) and (value in ("cpu", "cuda", "auto") or _CUDA_INDEX.fullmatch(value)):
        return value
    raise ConfigError(f"{key}={show(value)}: {DEVICE_ALLOWED}")


def device_name(value: Any, key: str = "device") -> str:
    """The device ``value`` names on this machine: ``auto`` becomes ``cuda`` where
    ``torch.cuda.is_available()``, else ``cpu``; ``cuda`` / ``cuda:N`` must exist here (``ConfigError``,
    one line, otherwise)."""
    value = check_device(value, key)
    if value == "cpu":
        return value
    import torch

    available = torch.cuda.is_available()
    if value == "auto":
        return "cuda" if available else "cpu"
    if not available:
        raise ConfigError(f"{key}={value}: CUDA is not available on this machine "
                          f"(torch.cuda.is_available() is false; torch {torch.__version__}, CUDA build "
                          f"{torch.version.cuda or 'none'}); use device=cpu, or device=auto to pick cuda where it is "
                          "available")
    count = torch.cuda.device_count()
    if value != "cuda" and int(value.split(":")[1]) >= count:
        raise ConfigError(f"{key}={value}: this machine has {count} CUDA device{'s' if count != 1 else ''} "
                          f"(cuda:0..cuda:{count - 1})")
    return value


def validate_config(cfg: DictConfig, *, device_here: bool = True) -> None:
    """Raise ``ConfigError("<key>=<value>: <what is allowed>")`` at the first bad value of ``cfg``.

    Reads only the config: call it before any env, network or file is made. ``device_here=False``
    checks the spelling of ``device`` but not that this machine has it (a run trained on cuda, read
    on a CPU-only machine).
    """
    r = _Reader(cfg)
    _run(r, device_here)
    algo = r.choice("algo.name", ALGOS)
    family = _model(r)
    kind = _env(r)
    if kind == "gym" and r.get("eval.video", optional=True) is True:
        r.fail("eval.video", True, "false for env.kind=gym (videos cover the maze, pacman and dmlab envs)")
    _extras(r, kind)
    if algo == "ppo":
        _ppo(r, family, kind)
    else:
        _q_learning(r, family)


def _run(r: _Reader, device_here: bool = True) -> None:
    r.integer("seed", 0, 2**32 - 1)  # numpy's seed range
    r.integer("total_frames", 1)
    device = r.get("device", allowed=DEVICE_ALLOWED)
    if device_here:
        device_name(device)  # cuda must exist on this machine
    else:
        check_device(device)
    r.integer("threads", 1)
    r.flag("check_finite", optional=True)
    r.integer("collector.workers", 1)
    r.choice("logger.backend", LOGGERS)
    r.integer("logger.log_interval", 1)
    r.flag("logger.progress")
    r.integer("checkpoint.interval", 0)  # 0: only at the end
    r.flag("checkpoint.replay_buffer")
    r.integer("eval.episodes", 1)
    r.integer("eval.interval", 0, optional=True)  # 0: no evaluation during training
    r.integer("eval.curve_episodes", 1, optional=True)
    r.integer("eval.max_steps", 1, null=True)  # null: the env's own limit
    r.flag("eval.video", optional=True)
    r.integer("eval.epsilon_episodes", 0, optional=True)  # 0: no epsilon-greedy evaluation
    r.number("eval.epsilon", 0.0, 1.0, optional=True)


def _model(r: _Reader) -> str:
    family = r.choice("model.family", FAMILIES)
    model = r.get("model")
    spiking = family not in ("ann", "drqn")
    allowed = {"family", "backbone", "hidden_sizes", *FAMILY_OPTIONS[family], *(INIT_KEYS if spiking else ())}
    for key in model:
        if key not in allowed:
            options = ", ".join(sorted(FAMILY_OPTIONS[family])) or "none beyond backbone and hidden_sizes"
            r.fail(f"model.{key}", r.get(f"model.{key}"), f"not an option of model.family={family} (its options: "
                                                          f"{options})")
    r.choice("model.backbone", ("auto", *BACKBONES))
    sizes = r.get("model.hidden_sizes")
    if not (isinstance(sizes, (list, ListConfig)) and len(sizes) > 0
            and all(isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in sizes)):
        r.fail("model.hidden_sizes", sizes, "a non-empty list of integers >= 1, e.g. [512, 512]")
    checks = {  # the LIF values' ranges are spiking/lif.py's LIF_RANGES, as LIFParameters checks them
        **{name: (lambda k, lo=lo, hi=hi, lo_open=lo_open: r.number(k, lo, hi, lo_open=lo_open))
           for name, (lo, hi, lo_open) in LIF_RANGES.items()},
        "surrogate": lambda k: r.choice(k, tuple(sorted(SURROGATES))),
        "detach_reset": r.flag,
        "beta": lambda k: r.number(k),
        "psi": lambda k: r.choice(k, PSI_READINGS),
        "tau_per_channel": r.flag,
        "time_steps": lambda k: r.integer(k, 1),
        "backend": lambda k: r.choice(k, BACKENDS),
        "synapse_backend": lambda k: r.choice(k, SYNAPSE_BACKENDS),
    }
    for key in sorted(FAMILY_OPTIONS[family] & set(model)):
        checks[key](f"model.{key}")
    if spiking:
        if "init" in model:
            r.choice("model.init", INIT_CHOICES)
        if "init_rate" in model:
            r.number("model.init_rate", 0.0, 1.0, lo_open=True, hi_open=True)
    if {"tau_min", "tau_max"} <= set(model) and model.tau_min > model.tau_max:
        r.fail("model.tau_min", model.tau_min, f"at most model.tau_max ({show(model.tau_max)})")
    if model.get("psi") == "input" and model.get("tau_per_channel"):
        r.fail("model.tau_per_channel", True, "false with model.psi=input (one tau per sample and layer: a layer's "
                                              "input has other channels than the layer)")
    return family


def _env(r: _Reader) -> str:
    kind = ENV_KINDS[r.choice("env.kind", tuple(ENV_KINDS))]  # the kind's record: its key, options, ranges
    r.integer("env.num_envs", 1, optional=True)  # the env's default collector.num_envs (maze, pacman)
    options = r.get("env.options", optional=True)
    if options is not _ABSENT and options is not None and not isinstance(options, DictConfig):
        r.fail("env.options", options, "a mapping of extra env keyword arguments, e.g. {}")
    key = f"env.{kind.pick}"
    value = r.get(key, allowed=kind.picks)
    if not kind.valid_pick(value):
        r.fail(key, value, kind.picks)
    for opt in kind.options:
        key = f"env.{opt.key}"
        if opt.type == "integer":
            r.integer(key, int(opt.lo), None if opt.hi is None else int(opt.hi), null=opt.null)
        elif opt.type == "number":
            r.number(key, opt.lo, opt.hi, hi_open=opt.hi_open)
        elif opt.type == "choice":
            r.choice(key, opt.choices)
        else:
            r.flag(key)
    return kind.name


def _extras(r: _Reader, kind: str) -> None:
    """The optional dependencies the config asks for are installed (else one line naming the extra)."""
    extra = ENV_KINDS[kind].extra
    needs = [("env.kind", kind, extra, "the envs of this kind")] if extra else []
    if r.get("eval.video", optional=True) is True:
        needs.append(("eval.video", True, "video", "videos"))
    for key, value, extra, feature in needs:
        try:
            require_extra(extra, feature)
        except MissingExtra as err:
            r.fail(key, value, str(err))


def _q_learning(r: _Reader, family: str) -> None:
    r.integer("collector.frames_per_batch", 1)
    r.integer("collector.num_envs", 1)
    r.flag("algo.double")
    r.number("algo.gamma", 0.0, 1.0)
    r.number("algo.lr", 0.0, lo_open=True)
    batch = r.integer("algo.batch_size", 1)
    buffer = r.integer("algo.buffer_size", 1)
    if buffer < batch:
        r.fail("algo.buffer_size", buffer, f"an integer >= algo.batch_size ({batch}): a smaller buffer never "
                                           "holds a minibatch, so no update would run")
    r.integer("algo.init_random_frames", 0)
    r.number("algo.train_every", 0.0, lo_open=True)
    r.choice("algo.target_update", ("hard", "soft"))
    r.integer("algo.hard_update_interval", 1)
    r.number("algo.soft_update_tau", 0.0, 1.0, lo_open=True)
    r.number("algo.eps_init", 0.0, 1.0)
    r.number("algo.eps_end", 0.0, 1.0)
    r.integer("algo.eps_decay_frames", 0)
    r.number("algo.max_grad_norm", 0.0, lo_open=True)
    r.number("algo.reward_scale", 0.0, lo_open=True, optional=True)
    r.choice("algo.loss", LOSSES)
    r.choice("algo.replay.mode", ("auto", "single", "slices"))
    length = r.integer("algo.replay.slice_len", 1)
    burn_in = r.integer("algo.replay.burn_in", 0)
    r.flag("algo.replay.half_state")
    cfg = r.get("algo")
    if replay_mode(cfg, family) == "slices" and burn_in >= length:  # replay_mode raises for drqn + single
        r.fail("algo.replay.burn_in", burn_in, f"an integer in 0..{length - 1} (below algo.replay.slice_len): "
                                               "burn-in steps are masked out of the loss")


def _ppo(r: _Reader, family: str, kind: str) -> None:
    r.number("algo.gamma", 0.0, 1.0)
    r.number("algo.gae_lambda", 0.0, 1.0)
    r.number("algo.actor_lr", 0.0, lo_open=True)
    r.number("algo.critic_lr", 0.0, lo_open=True)
    r.integer("algo.epochs", 1)
    r.number("algo.clip_epsilon", 0.0, lo_open=True)
    r.number("algo.entropy_coeff", 0.0)
    r.number("algo.critic_coeff", 0.0)
    envs = r.integer("algo.num_envs", 1)
    steps = r.integer("algo.rollout_len", 1)
    r.choice("algo.minibatch", ("auto", "transitions", "rows"))
    minibatch_scheme(r.get("algo"), family)  # drqn needs rows
    r.integer("algo.minibatch_size", 1)
    r.integer("algo.minibatch_rows", 1)
    r.number("algo.max_grad_norm", 0.0, lo_open=True)
    if r.flag("algo.continuous") and kind != "maze":
        r.fail("algo.continuous", True, f"needs a maze env (PointMaze forces); env.kind={kind} has discrete "
                                        "actions only")
    # PPO's batch is [algo.num_envs, algo.rollout_len]; conf/algo/ppo.yaml points the collector's keys at it
    if r.get("collector.num_envs") != envs:
        r.fail("collector.num_envs", r.get("collector.num_envs"),
               f"algo=ppo steps algo.num_envs={envs} envs; set algo.num_envs instead")
    fpb = r.get("collector.frames_per_batch")
    if fpb is not None and fpb != envs * steps:
        hint = (f"; for {show(fpb)} frames set algo.rollout_len={fpb // envs}"
                if isinstance(fpb, int) and not isinstance(fpb, bool) and fpb > 0 and fpb % envs == 0 else "")
        r.fail("collector.frames_per_batch", fpb,
               f"algo=ppo collects algo.num_envs x algo.rollout_len = {envs} x {steps} = {envs * steps} frames a batch "
               f"(null or that value){hint}")
