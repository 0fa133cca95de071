"""The TorchRL collector a config describes: how many envs step together and how many frames a batch holds."""

from __future__ import annotations

from omegaconf import DictConfig
from torchrl.collectors import Collector, MultiSyncCollector

from .builders import build_env, env_factory, resolve_device


def collector_envs(cfg: DictConfig) -> int:
    """Envs (boards) one collector steps together: ``collector.num_envs`` (under PPO it follows
    ``algo.num_envs``: conf/algo/ppo.yaml interpolates it, ``validate_config`` refuses another value)."""
    return int(cfg.collector.num_envs)


def make_collector(cfg: DictConfig, policy, remaining: int, env=None):
    """``collector.num_envs`` envs, ``collector.frames_per_batch`` frames a batch (rounded up to a whole
    number of steps of all envs, as the collector would, without its warning); under algo=ppo the batch is
    ``[algo.num_envs, algo.rollout_len]`` (conf/algo/ppo.yaml points the collector's keys at it, and
    ``validate_config`` refuses a collector value that disagrees). ``env``: the env to collect from,
    built with ``collector_envs(cfg)`` boards (default: built here; ignored with ``collector.workers`` > 1).
    The envs step on the CPU; the policy acts on ``cfg.device`` and the batches are stored there (on the
    CPU the collector keeps its defaults: naming the device adds tensordict casts to every step)."""
    device = resolve_device(cfg)
    devices = {} if device.type == "cpu" else {"env_device": "cpu", "policy_device": device, "storing_device": device}
    num_envs = collector_envs(cfg)
    continuous = bool(cfg.algo.get("continuous", False))
    frames = cfg.collector.frames_per_batch  # null under PPO: its [num_envs, rollout_len] batch
    frames = num_envs * int(cfg.algo.rollout_len) if frames is None else int(frames)
    frames_per_batch = -(-frames // num_envs) * num_envs
    workers = int(cfg.collector.workers)
    if workers > 1:
        fns = [env_factory(cfg.env, cfg.seed + 1000 * i, num_envs, continuous) for i in range(workers)]
        return MultiSyncCollector(fns, policy, frames_per_batch=frames_per_batch * workers, total_frames=remaining,
                                  auto_register_policy_transforms=True, **devices)
    env = build_env(cfg.env, cfg.seed, num_envs, continuous) if env is None else env
    return Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=remaining,
                     auto_register_policy_transforms=True, **devices)
