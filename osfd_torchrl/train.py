"""Training entry point: ``python -m osfd_torchrl.train [algo=...] [model=...] [env=...] [overrides]``.

Read top to bottom: config (checked whole first, ``training/validate.py``) -> env -> networks -> learner
(TorchRL losses) -> collector -> loop (store, update, log, checkpoint) -> final deterministic
evaluation -> files in the run directory:
``config.yaml``, ``run.json`` (commit, command, config-group choices), ``metrics.csv``,
``checkpoint.pt`` (and ``replay_buffer.<frames>.<token>.pt`` with ``checkpoint.replay_buffer=true``),
``eval_curve.csv`` (``eval.interval`` > 0: the greedy policy evaluated every that many frames, from frame 0),
``eval.json`` (with the energy of the evaluation episodes), ``membranes.pt`` and
``membranes_training.pt`` (spiking models), ``learning_curve.png``, ``logs/`` (the logger's scalars),
``videos/`` (``eval.video=true``: one video per evaluation episode);
Hydra adds ``.hydra/`` (the composed config, its own config, the overrides) and ``train.log``.

``device`` (cpu, cuda, cuda:N, auto: cuda where available; the saved ``config.yaml`` records the device
used): the networks, target networks, losses, replay storage and collected batches live there; the envs
step on the CPU (the collector moves each step's tensordict to the policy and its actions back).

A bad config value stops the run before anything is built: ``error: <key>=<value>: <what is allowed>``,
exit status 2. ``check_finite`` (on by default) stops it at the first NaN/inf in a collected batch, a
loss or a gradient norm: ``error: non-finite <key> at frame ...``, exit status 1.

The run directory is one run's (``training/run_dir.py``): locked while it trains, a fresh run only in
an empty one, every file replaced whole. ``resume`` continues from ``checkpoint.pt`` with the run's own
``config.yaml`` (``training/resume.py``) and writes nothing before the checkpoint has loaded; the
checkpoint loads with ``weights_only=True`` (``training/checkpoint.py``).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from .errors import ConfigError, Interrupted, NonFiniteError, RunWriteError
from .extras import MissingExtra
from .modules.diagnostics import find_cores, spiking_stats
from .training.builders import build_env, resolve_backbone, resolve_device
from .training.checkpoint import (
    CHECKPOINT,
    CheckpointRefused,
    load_checkpoint,
    load_tensors,
    model_identity,
    save_checkpoint,
)
from .training.collectors import collector_envs, make_collector
from .training.evaluate import (
    CURVE_SEED_OFFSET,
    EVAL_SEED_OFFSET,
    epsilon_evaluation,
    evaluate,
    metered_evaluation,
    video_recorder,
)
from .training.faults import pause_point
from .training.learner import init_observations, make_learner
from .training.metrics import CURVE_COLUMNS, MetricsCSV, plot_learning_curve, truncate_logger_files
from .training.provenance import training_code_digest
from .training.resume import check_same_config, resumed_config
from .training.run_dir import RunLock, check_fresh, remove_stale_temps, write_text, write_torch
from .training.schedule import Every
from .training.validate import validate_config


def _resume_path(resume) -> str | None:
    """``resume=<dir>``'s directory; None for ``resume=true`` (the run is ``hydra.run.dir``) or unset."""
    return None if resume is None or isinstance(resume, bool) or str(resume).lower() in ("true", "false") \
        else str(resume)


# conf/config.yaml's hydra section: resume=<dir> makes <dir> Hydra's run directory (no stray new one),
# and a resume does not rewrite the run's .hydra/ record with the resuming command line
OmegaConf.register_new_resolver("osfd_run_dir", lambda resume, default: _resume_path(resume) or default,
                                replace=True)
OmegaConf.register_new_resolver("osfd_hydra_subdir", lambda resume: None if resume else ".hydra", replace=True)


def make_logger(cfg: DictConfig, run_dir: Path):
    # here, not at the top: the tensorboard and wandb loggers' modules are optional (their own extras)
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


def membrane_snapshot(core, data, prefix: str, n: int = 2000) -> dict[str, torch.Tensor]:
    """Up to ``n`` residual membrane values per LIF layer from a collected batch (copied to the CPU);
    none for a core that carries no membrane."""
    if core.membrane_key is None:
        return {}
    return {f"{prefix}lif{i}": v.flatten()[:n].to("cpu", copy=True)
            for i, v in enumerate(core.layer_views(data["next", core.membrane_key], "v"))}


def episode_stats(data) -> dict[str, list[float]]:
    ends = data["next", "done"].squeeze(-1)
    out = {"returns": data["next", "episode_reward"][ends].flatten().tolist(),
           "lengths": data["next", "step_count"][ends].flatten().tolist()}
    if ("next", "success") in data.keys(True):
        out["success"] = data["next", "success"][ends].flatten().float().tolist()
    return out


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train in ``run_dir``, held exclusively (an OS lock) while it runs; returns the evaluation."""
    validate_config(cfg)  # every value, once, before anything is built or written (ConfigError)
    run_dir = Path(run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunWriteError(f"{run_dir}: cannot be created ({err.strerror or err})") from None
    with RunLock(run_dir):
        return _train(cfg, run_dir)


def machine_memory() -> int:
    """This machine's physical memory in bytes (0 where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 0


def check_replay_fits(cfg: DictConfig, learner, env) -> None:
    """``ConfigError`` before anything is written where ``algo.buffer_size`` transitions cannot fit in this
    machine's memory (the storage reserves them at its first write; the run would die of it hours in)."""
    if getattr(learner, "buffer", None) is None or resolve_device(cfg).type != "cpu":
        return
    item = learner.replay_item_bytes(env)
    held = min(int(cfg.algo.buffer_size), int(cfg.total_frames))  # what the run ever writes into it
    need, have = held * item, machine_memory()
    if have and need > have:
        raise ConfigError(f"algo.buffer_size={cfg.algo.buffer_size}: the replay buffer would hold {held:,} "
                          f"transitions of {item:,} bytes ({need / 1e9:.1f} GB), more than this machine's "
                          f"{have / 1e9:.1f} GB of memory; at most {have // item:,} transitions fit")


def restore_or_start(cfg: DictConfig, run_dir: Path, learner, saved: DictConfig | None) -> dict:
    """The counters to train from: the checkpoint's on resume (the learner loaded from it; an extended
    ``total_frames`` written into the run's config), zeros for a fresh run (its config written)."""
    counters = {"frames": 0, "episodes": 0, "wall_time": 0.0}
    if cfg.resume:
        counters = load_checkpoint(run_dir, learner, replay=bool(cfg.checkpoint.replay_buffer), cfg=cfg)
        # a run's last batch may overshoot its total (whole steps of every board): it is then complete, and
        # resuming it runs what is left, the final evaluation; a total below both is a shortening
        if int(cfg.total_frames) < min(counters["frames"], int(saved.total_frames)):
            raise ConfigError(f"total_frames={cfg.total_frames}: the run in {run_dir} has trained "
                              f"{counters['frames']} frames already (resume can extend a run, not shorten it)")
        remove_stale_temps(run_dir)  # a killed run's unfinished temp files
        if int(cfg.total_frames) != int(saved.total_frames):  # extended: from now on the run's config says so
            saved.total_frames = int(cfg.total_frames)
            write_text(run_dir / "config.yaml", OmegaConf.to_yaml(saved, resolve=True))
        print(f"resume: {run_dir} from frame {counters['frames']} of {cfg.total_frames}", file=sys.stderr)
    else:
        write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
        write_text(run_dir / "run.json", json.dumps(run_info(cfg), indent=2))
    return counters


def metrics_row(counters: dict, updates: int, window: dict[str, list], data) -> dict[str, float]:
    """One ``metrics.csv`` row: counters, the means over the log window, the policy's entropy."""
    row = {"frames": counters["frames"], "updates": updates, "episodes": counters["episodes"],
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
    return row


def curve_evaluation(cfg: DictConfig, learner, counters: dict) -> dict[str, float]:
    """One ``eval_curve.csv`` row: ``eval.curve_episodes`` deterministic episodes of the current policy on
    a fresh env with the same seed every time (each point starts from the same boards). The global RNGs
    are put back afterwards, so a run with the curve trains exactly as one without it."""
    np_state, py_state = np.random.get_state(), random.getstate()
    with torch.random.fork_rng(devices=[]):  # training draws the same numbers with or without the curve
        env = build_env(cfg.env, cfg.seed + CURVE_SEED_OFFSET, 1, bool(cfg.algo.get("continuous", False)))
        result = evaluate(env, learner.eval_policy, int(cfg.eval.curve_episodes), cfg.eval.max_steps)
        env.close()
    np.random.set_state(np_state)
    random.setstate(py_state)
    return {"frames": counters["frames"], "wall_time": round(counters["wall_time"], 2),
            "episodes": result["episodes"], "mean": result["mean"], "std": result["std"],
            "success_rate": result.get("success_rate")}


def final_evaluation(cfg: DictConfig, learner, counters: dict, run_dir: Path) -> dict:
    """Deterministic episodes of the final policy on a fresh env, with the energy they cost."""
    eval_env = build_env(cfg.env, cfg.seed + EVAL_SEED_OFFSET, 1, bool(cfg.algo.get("continuous", False)))
    with video_recorder(cfg, eval_env, learner.eval_policy, run_dir) as recorder:  # eval.video: videos/
        pause_point("evaluation", counters["frames"])
        result, membranes = metered_evaluation(eval_env, learner.eval_policy, cfg.eval.episodes,
                                               cfg.eval.max_steps, recorder=recorder)
    if membranes:
        write_torch(run_dir / "membranes.pt", membranes)
    eps_episodes = int(cfg.eval.get("epsilon_episodes", 0) or 0)
    if eps_episodes:  # the same boards again, acting epsilon-greedily: DQN's own evaluation protocol
        eps_env = build_env(cfg.env, cfg.seed + EVAL_SEED_OFFSET, 1, bool(cfg.algo.get("continuous", False)))
        result["epsilon_eval"] = epsilon_evaluation(eps_env, learner.eval_policy, eps_episodes,
                                                    float(cfg.eval.get("epsilon", 0.05)), cfg.seed + EVAL_SEED_OFFSET,
                                                    cfg.eval.max_steps)
        eps_env.close()
    result.update(frames=counters["frames"], algo=cfg.algo.name, model=cfg.model.family, env=cfg.env.label,
                  seed=cfg.seed, wall_time=counters["wall_time"])
    return result


def _train(cfg: DictConfig, run_dir: Path) -> dict:
    resolve_backbone(cfg)
    resolve_device(cfg)  # device=auto: the device it picks, as the saved config.yaml records it
    if cfg.resume:  # the run's own config (main() makes it so); nothing is written before the checkpoint loads
        if not (run_dir / CHECKPOINT).exists():
            raise ConfigError(f"resume: no {CHECKPOINT} in {run_dir} (a run stopped before its first checkpoint "
                              "cannot be resumed: start it anew in a new directory)")
        saved = check_same_config(cfg, run_dir)
    else:
        check_fresh(run_dir)
        saved = None
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    random.seed(cfg.seed)

    # the collector's env gives the learner its specs (one env built, not a probe and then the batch)
    workers = int(cfg.collector.workers)
    env = build_env(cfg.env, cfg.seed, 1 if workers > 1 else collector_envs(cfg), bool(cfg.algo.get("continuous",
                                                                                                     False)))
    learner = make_learner(cfg, env, init_obs=None if cfg.resume else init_observations(cfg))
    check_replay_fits(cfg, learner, env)
    counters = restore_or_start(cfg, run_dir, learner, saved)
    cores = list(zip(find_cores(learner.policy), learner.core_prefixes))  # (core, its metrics prefix)
    extra = []
    for core, prefix in cores:
        for i in range(len(core.synapses)):
            extra += [f"{prefix}rate_l{i}", f"{prefix}tau_l{i}"]
    metrics = MetricsCSV(run_dir / "metrics.csv", extra)
    if cfg.resume:  # rows logged after the checkpoint are redone: drop them (and any torn or bad line)
        dropped = metrics.truncate_after(counters["frames"]) + truncate_logger_files(run_dir / "logs",
                                                                                     counters["frames"])
        for line in dropped:
            print(f"warning: resume dropped {line}", file=sys.stderr)
        if cfg.logger.backend != "csv":
            print(f"warning: logger.backend={cfg.logger.backend} keeps what it logged after frame "
                  f"{counters['frames']} (it cannot be cut back); metrics.csv is the run's record", file=sys.stderr)
    curve_every = int(cfg.eval.get("interval", 0) or 0)
    curve = MetricsCSV(run_dir / "eval_curve.csv", [], columns=CURVE_COLUMNS) if curve_every else None
    if curve is not None and cfg.resume:
        for line in curve.truncate_after(counters["frames"]):
            print(f"warning: resume dropped {line}", file=sys.stderr)
    logger = make_logger(cfg, run_dir)

    total = int(cfg.total_frames)
    collector = make_collector(cfg, learner.policy, max(total - counters["frames"], 1),
                               env=None if workers > 1 else env)
    bar = tqdm(total=total, initial=counters["frames"], disable=not cfg.logger.progress, unit="frame",
               desc=f"{cfg.algo.name}/{cfg.model.family}/{cfg.env.label}")
    window = {"returns": [], "lengths": [], "success": [], "loss": [], "epsilon": [], "entropy": [],
              "clip_fraction": []}
    log_due = Every(cfg.logger.log_interval, counters["frames"])
    checkpoint_due = Every(cfg.checkpoint.interval, counters["frames"])  # 0: only at the end
    curve_due = Every(curve_every, counters["frames"])  # 0: no curve
    start = time.time() - counters["wall_time"]
    if curve is not None:
        if counters["frames"] == 0:  # the untrained policy: where every curve starts
            curve.write(curve_evaluation(cfg, learner, counters))
            start = time.time()
    snapshots: dict[int, dict[str, torch.Tensor]] = {}
    for data in collector:
        if counters["frames"] >= total:
            break
        counters["frames"] += data.numel()
        pause_point("collection", counters["frames"])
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
        if log_due.due(counters["frames"], force=counters["frames"] >= total):
            counters["wall_time"] = time.time() - start
            row = metrics_row(counters, learner.updates, window, data)
            for core, prefix in cores:
                row.update(spiking_stats(core, data, prefix))
                snapshots.setdefault(counters["frames"], {}).update(membrane_snapshot(core, data, prefix))
            metrics.write(row)
            for k, v in row.items():
                if isinstance(v, (int, float)):
                    logger.log_scalar(k, v, step=counters["frames"])
            if "return_mean" in row:
                bar.set_postfix(ret=f"{row['return_mean']:.3g}", succ=f"{row.get('success_rate', float('nan')):.2f}")
            window = {k: [] for k in window}
        if curve_due.due(counters["frames"]):
            counters["wall_time"] = time.time() - start
            began = time.time()
            curve.write(curve_evaluation(cfg, learner, counters))
            start += time.time() - began  # the training's wall time leaves the evaluation out
        if checkpoint_due.due(counters["frames"]):
            counters["wall_time"] = time.time() - start
            save_checkpoint(run_dir, learner, counters, replay=bool(cfg.checkpoint.replay_buffer),
                            identity=model_identity(cfg))
    bar.close()
    collector.shutdown()
    counters["wall_time"] = time.time() - start
    save_checkpoint(run_dir, learner, counters, replay=bool(cfg.checkpoint.replay_buffer), identity=model_identity(cfg))
    if snapshots:  # membrane distributions at a few points of training (first, middle, last log rows)
        keep = sorted(snapshots)
        keep = sorted({keep[0], keep[len(keep) // 2], keep[-1]})
        write_torch(run_dir / "membranes_training.pt", {f: snapshots[f] for f in keep})

    result = final_evaluation(cfg, learner, counters, run_dir)
    write_text(run_dir / "eval.json", json.dumps(result, indent=2))
    try:
        plot_learning_curve(run_dir / "metrics.csv", run_dir / "learning_curve.png",
                            f"{cfg.algo.name} / {cfg.model.family} / {cfg.env.label} / seed {cfg.seed}")
    except MissingExtra as err:  # the run is complete without its picture
        print(f"warning: not drawn: {err}", file=sys.stderr)
    succ = f", success {result['success_rate']:.0%}" if "success_rate" in result else ""
    print(f"{cfg.algo.name}/{cfg.model.family} on {cfg.env.label} seed {cfg.seed}: {counters['frames']} frames in "
          f"{counters['wall_time']:.0f}s; eval over {result['episodes']} episodes: return {result['mean']:.3f} "
          f"± {result['std']:.3f}{succ}  ({run_dir})")
    return result


def run_info(cfg: DictConfig) -> dict:
    """The package commit, the digest of its training code (``training/provenance.py``: a study pools runs
    of one), the command that re-runs this run alone and its config-group choices (which a resume checks a
    group override such as ``model=ann`` against)."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                                cwd=Path(__file__).parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    try:
        overrides, choices = hydra_overrides()
        overrides = [o for o in overrides if o.startswith("hydra.searchpath=")
                     or not o.startswith(("hydra.", "resume"))]
    except ValueError:  # composed without @hydra.main (tests, notebooks)
        overrides = [f"algo={cfg.algo.name}", f"model={cfg.model.family}", f"seed={cfg.seed}"]
        choices = None
    return {"commit": commit, "training_code": training_code_digest(),
            "command": " ".join(["python -m osfd_torchrl.train", *overrides]), "choices": choices}


def hydra_overrides() -> tuple[list[str], dict[str, str]]:
    """The command line's overrides (with a ``hydra.searchpath`` one, first) and the options of the project's
    config groups (algo, model, env)."""
    hc = HydraConfig.get()
    choices = {k: v for k, v in hc.runtime.choices.items() if not k.startswith("hydra")}
    # a search path is part of what the run is (configs outside the package): the command keeps it
    search = [o for o in hc.overrides.hydra if o.startswith("hydra.searchpath=")]
    return [*search, *hc.overrides.task], choices


def run_directory(cfg: DictConfig) -> Path:
    if _resume_path(cfg.resume):
        return Path(_resume_path(cfg.resume))
    return Path(HydraConfig.get().runtime.output_dir)


def _on_sigterm(signum, frame):
    raise Interrupted()


def resume_hint(run_dir: Path) -> str:
    """Where a stopped run goes on from: the command, and its last checkpoint's frame (read, not trusted)."""
    cmd = f"python -m osfd_torchrl.train resume={run_dir}"
    try:
        frames = int(load_tensors(run_dir / CHECKPOINT)["counters"]["frames"])
    except (CheckpointRefused, KeyError, TypeError, ValueError):
        return f"no checkpoint in {run_dir} yet: start the run anew in a new directory"
    return f"resume with `{cmd}` (from its checkpoint at frame {frames})"


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    previous = signal.signal(signal.SIGTERM, _on_sigterm)  # a cluster's stop ends the run as Ctrl-C does
    run_dir = None
    try:
        run_dir = run_directory(cfg)
        if cfg.resume:  # the run's own config.yaml; a conflicting override is refused
            cfg = resumed_config(cfg, run_dir, *hydra_overrides())
        result = train(cfg, run_dir)
    except ConfigError as err:  # a bad value or combination: nothing was trained
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except NonFiniteError as err:  # check_finite: a NaN/inf in a batch, a loss or a gradient norm
        print(f"error: {err}", file=sys.stderr)
        sys.exit(1)
    except RunWriteError as err:  # a full disk, a read-only directory: the files it replaces are intact
        where = f"; {resume_hint(run_dir)} once it can be written" if run_dir is not None else ""
        print(f"error: {err}{where}", file=sys.stderr)
        sys.exit(1)
    except (KeyboardInterrupt, Interrupted) as err:
        what = "terminated (SIGTERM)" if isinstance(err, Interrupted) else "interrupted (Ctrl-C)"
        where = f": {resume_hint(run_dir)}" if run_dir is not None else ""
        print(f"{what}{where}", file=sys.stderr)
        sys.exit(143 if isinstance(err, Interrupted) else 130)
    finally:
        signal.signal(signal.SIGTERM, previous)
    return result["mean"]


if __name__ == "__main__":
    main()
