"""Training entry point: ``python -m osfd_torchrl.train [algo=...] [model=...] [env=...] [overrides]``.

Read top to bottom: config -> env -> networks -> learner (TorchRL losses) -> collector -> loop
(store, update, log, checkpoint) -> final deterministic evaluation -> files in the run directory:
``config.yaml``, ``metrics.csv``, ``checkpoint.pt``, ``eval.json`` (with the energy of the evaluation
episodes), ``membranes.pt`` (spiking models), ``learning_curve.png``, ``logs/``.
"""

from __future__ import annotations

import json
import os
import random
import sys
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import Bounded, OneHot

from .algorithms import ConfigError, make_ppo_learner, make_q_learner
from .energy import EnergyMeter
from .modules.diagnostics import find_cores, spiking_stats
from .training.builders import build_env, build_model, env_factory, resolve_backbone
from .training.evaluate import evaluate
from .training.metrics import MetricsCSV, plot_learning_curve

CHECKPOINT = "checkpoint.pt"


def make_learner(cfg: DictConfig, env):
    """Networks and the TorchRL learner for ``cfg.algo`` on ``env``'s specs."""
    resolve_backbone(cfg)  # model.backbone=auto: the env's choice (train() resolves it before saving the config)
    obs_shape = env.observation_spec["observation"].shape[env.batch_dims:]
    spec = env.action_spec_unbatched
    family = cfg.model.family
    if cfg.algo.name == "ppo":
        continuous = isinstance(spec, Bounded) and not isinstance(spec, OneHot)
        n_out = 2 * spec.shape[-1] if continuous else spec.shape[-1]
        actor = build_model(cfg.model, obs_shape, n_out, out_key="params" if continuous else "logits",
                            state_prefix="actor")
        critic = build_model(cfg.model, obs_shape, 1, out_key="state_value", state_prefix="critic")
        return make_ppo_learner(cfg.algo, actor, critic, spec, continuous, family)
    if not isinstance(spec, OneHot):
        raise ConfigError(f"algo={cfg.algo.name} needs a discrete action space; env {cfg.env.label} has "
                          f"{type(spec).__name__} actions (use algo=ppo)")
    net = build_model(cfg.model, obs_shape, spec.shape[-1])
    state_keys = [k for k in net.in_keys if k not in ("observation", "is_init")]  # LIF or LSTM state
    return make_q_learner(cfg.algo, net, spec, state_keys, family)


def make_collector(cfg: DictConfig, policy, remaining: int):
    ppo = cfg.algo.name == "ppo"
    num_envs = cfg.algo.num_envs if ppo else int(cfg.collector.num_envs)
    continuous = bool(cfg.algo.get("continuous", False))
    frames_per_batch = num_envs * cfg.algo.rollout_len if ppo else cfg.collector.frames_per_batch
    workers = int(cfg.collector.workers)
    if workers > 1:
        fns = [env_factory(cfg.env, cfg.seed + 1000 * i, num_envs, continuous) for i in range(workers)]
        return MultiSyncCollector(fns, policy, frames_per_batch=frames_per_batch * workers, total_frames=remaining,
                                  auto_register_policy_transforms=True)
    env = build_env(cfg.env, cfg.seed, num_envs, continuous)
    return Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=remaining,
                     auto_register_policy_transforms=True)


def make_logger(cfg: DictConfig, run_dir: Path):
    from torchrl.record.loggers import CSVLogger, TensorboardLogger, WandbLogger

    name = f"{cfg.algo.name}-{cfg.model.family}-{cfg.env.label}-seed{cfg.seed}"
    backend = cfg.logger.backend
    if backend == "csv":
        return CSVLogger(name, log_dir=str(run_dir / "logs"))
    if backend == "tensorboard":
        return TensorboardLogger(name, log_dir=str(run_dir / "logs"))
    if backend == "wandb":
        return WandbLogger(name, offline=True, save_dir=str(run_dir / "logs"), project="osfd_torchrl")
    raise ConfigError(f"logger.backend must be csv, tensorboard or wandb, got {backend!r}")


def save_checkpoint(path: Path, learner, counters: dict, cfg: DictConfig) -> None:
    state = {"learner": learner.state_dict(), "counters": counters,
             "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}}
    if cfg.checkpoint.replay_buffer and hasattr(learner, "buffer"):
        learner.buffer.dumps(str(path.parent / "replay_buffer"))
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)  # atomic: a crash never leaves half a checkpoint


def membrane_snapshot(core, data, prefix: str, n: int = 2000) -> dict[str, torch.Tensor]:
    """Up to ``n`` residual membrane values per LIF layer from a collected batch."""
    return {f"{prefix}lif{i}": data["next", k].flatten()[:n].clone() for i, k in enumerate(core.membrane_keys)}


def episode_stats(data) -> dict[str, list[float]]:
    ends = data["next", "done"].squeeze(-1)
    out = {"returns": data["next", "episode_reward"][ends].flatten().tolist(),
           "lengths": data["next", "step_count"][ends].flatten().tolist()}
    if ("next", "success") in data.keys(True):
        out["success"] = data["next", "success"][ends].flatten().float().tolist()
    return out


def train(cfg: DictConfig, run_dir: Path) -> dict:
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = run_dir / CHECKPOINT
    if cfg.resume and not ckpt_path.exists():
        raise ConfigError(f"resume: no {CHECKPOINT} in {run_dir}")
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    random.seed(cfg.seed)
    resolve_backbone(cfg)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    (run_dir / "run.json").write_text(json.dumps(run_info(cfg), indent=2))

    probe = build_env(cfg.env, cfg.seed, 1, bool(cfg.algo.get("continuous", False)))
    learner = make_learner(cfg, probe)
    counters = {"frames": 0, "episodes": 0, "wall_time": 0.0}
    if cfg.resume:
        state = torch.load(ckpt_path, weights_only=False)
        learner.load_state_dict(state["learner"])
        counters = state["counters"]
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])
        random.setstate(state["rng"]["python"])
        if cfg.checkpoint.replay_buffer and hasattr(learner, "buffer") and (run_dir / "replay_buffer").exists():
            learner.buffer.loads(str(run_dir / "replay_buffer"))
    cores = find_cores(learner.policy)
    prefixes = ["actor_", "critic_"] if cfg.algo.name == "ppo" else [""]
    extra = []
    for core, prefix in zip(cores, prefixes):
        for i in range(len(core.synapses)):
            extra += [f"{prefix}rate_l{i}", f"{prefix}tau_l{i}"]
    metrics = MetricsCSV(run_dir / "metrics.csv", extra)
    if cfg.resume:
        metrics.truncate_after(counters["frames"])
    logger = make_logger(cfg, run_dir)

    total = int(cfg.total_frames)
    collector = make_collector(cfg, learner.policy, max(total - counters["frames"], 1))
    from tqdm import tqdm

    bar = tqdm(total=total, initial=counters["frames"], disable=not cfg.logger.progress, unit="frame",
               desc=f"{cfg.algo.name}/{cfg.model.family}/{cfg.env.label}")
    window = {"returns": [], "lengths": [], "success": [], "loss": [], "epsilon": [], "entropy": [],
              "clip_fraction": []}
    next_log = (counters["frames"] // cfg.logger.log_interval + 1) * cfg.logger.log_interval
    next_ckpt = (counters["frames"] // cfg.checkpoint.interval + 1) * cfg.checkpoint.interval \
        if cfg.checkpoint.interval else None
    start = time.time() - counters["wall_time"]
    snapshots: dict[int, dict[str, torch.Tensor]] = {}
    for data in collector:
        if counters["frames"] >= total:
            break
        counters["frames"] += data.numel()
        eps = episode_stats(data)
        counters["episodes"] += len(eps["returns"])
        for k in ("returns", "lengths", "success"):
            window[k] += eps.get(k, [])
        out = learner.update(data, counters["frames"])
        for k in ("loss", "epsilon", "entropy", "clip_fraction"):
            if k in out:
                window[k].append(out[k])
        collector.update_policy_weights_()
        bar.update(data.numel())
        if counters["frames"] >= next_log or counters["frames"] >= total:
            counters["wall_time"] = time.time() - start
            row = {"frames": counters["frames"], "updates": learner.updates, "episodes": counters["episodes"],
                   "wall_time": round(counters["wall_time"], 2)}
            if window["returns"]:
                row.update(return_mean=float(np.mean(window["returns"])), return_last=window["returns"][-1],
                           episode_length=float(np.mean(window["lengths"])))
            if window["success"]:
                row["success_rate"] = float(np.mean(window["success"]))
            for k in ("loss", "epsilon", "entropy", "clip_fraction"):
                if window[k]:
                    row[k] = float(np.mean(window[k]))
            if "action_value" in data.keys():  # Q-learning: entropy of softmax(Q), the paper's DQN entropy
                q = data["action_value"].float()
                row["entropy"] = float(-(q.softmax(-1) * q.log_softmax(-1)).sum(-1).mean())
            for core, prefix in zip(cores, prefixes):
                row.update(spiking_stats(core, data, prefix))
                snapshots.setdefault(counters["frames"], {}).update(membrane_snapshot(core, data, prefix))
            metrics.write(row)
            for k, v in row.items():
                if isinstance(v, (int, float)):
                    logger.log_scalar(k, v, step=counters["frames"])
            if "return_mean" in row:
                bar.set_postfix(ret=f"{row['return_mean']:.3g}", succ=f"{row.get('success_rate', float('nan')):.2f}")
            window = {k: [] for k in window}
            next_log += cfg.logger.log_interval
        if next_ckpt is not None and counters["frames"] >= next_ckpt:
            counters["wall_time"] = time.time() - start
            save_checkpoint(ckpt_path, learner, counters, cfg)
            next_ckpt += cfg.checkpoint.interval
        stop = cfg.debug.stop_after_frames
        if stop is not None and counters["frames"] >= stop:
            bar.close()
            sys.stdout.flush()
            os._exit(3)  # simulated crash: no shutdown, no final files
    bar.close()
    collector.shutdown()
    counters["wall_time"] = time.time() - start
    save_checkpoint(ckpt_path, learner, counters, cfg)
    if snapshots:  # membrane distributions at a few points of training (first, middle, last log rows)
        keep = sorted(snapshots)
        keep = sorted({keep[0], keep[len(keep) // 2], keep[-1]})
        torch.save({f: snapshots[f] for f in keep}, run_dir / "membranes_training.pt")

    eval_env = build_env(cfg.env, cfg.seed + 10_000, 1, bool(cfg.algo.get("continuous", False)))
    with EnergyMeter(learner.eval_policy) as meter:  # real synaptic operations of the evaluation episodes
        result = evaluate(eval_env, learner.eval_policy, cfg.eval.episodes, cfg.eval.max_steps)
    result["energy"] = meter.summary()
    result["energy"]["energy_uj_per_episode"] = (result["energy"]["energy_pj_per_decision"] * 1e-6
                                                 * result["energy"]["decisions"] / max(result["episodes"], 1))
    if meter.membranes():
        torch.save(meter.membranes(), run_dir / "membranes.pt")
    result.update(frames=counters["frames"], algo=cfg.algo.name, model=cfg.model.family, env=cfg.env.label,
                  seed=cfg.seed, wall_time=counters["wall_time"])
    (run_dir / "eval.json").write_text(json.dumps(result, indent=2))
    plot_learning_curve(run_dir / "metrics.csv", run_dir / "learning_curve.png",
                        f"{cfg.algo.name} / {cfg.model.family} / {cfg.env.label} / seed {cfg.seed}")
    succ = f", success {result['success_rate']:.0%}" if "success_rate" in result else ""
    print(f"{cfg.algo.name}/{cfg.model.family} on {cfg.env.label} seed {cfg.seed}: {counters['frames']} frames in "
          f"{counters['wall_time']:.0f}s; eval over {result['episodes']} episodes: return {result['mean']:.3f} "
          f"± {result['std']:.3f}{succ}  ({run_dir})")
    return result


def run_info(cfg: DictConfig) -> dict:
    """The package commit and the command that re-runs this run alone."""
    import subprocess

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                                cwd=Path(__file__).parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    try:
        from hydra.core.hydra_config import HydraConfig

        overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith(("hydra.", "resume"))]
    except ValueError:  # composed without @hydra.main (tests, notebooks)
        overrides = [f"algo={cfg.algo.name}", f"model={cfg.model.family}", f"seed={cfg.seed}"]
    return {"commit": commit, "command": " ".join(["python -m osfd_torchrl.train", *overrides])}


def run_directory(cfg: DictConfig) -> Path:
    if cfg.resume and cfg.resume is not True and str(cfg.resume).lower() != "true":
        return Path(str(cfg.resume))
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    try:
        result = train(cfg, run_directory(cfg))
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    return result["mean"]


if __name__ == "__main__":
    main()
