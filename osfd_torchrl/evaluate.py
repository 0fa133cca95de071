"""Evaluate and watch a trained run: deterministic episodes of its policy, their returns, success, lengths
and measured energy per decision, and with --video one video per episode.

    python -m osfd_torchrl.evaluate RUN_DIR [--episodes N] [--seed S] [--epsilon E] [--video] [KEY=VALUE ...]

RUN_DIR is a training run's directory (its config.yaml and checkpoint.pt; nothing in it is executed:
the weights load with torch.load(weights_only=True)). KEY=VALUE pairs change the env
(env.max_steps=50, env.task=s_shape, noise=0.2, ...; values read as YAML; the observation's shape must
stay). By default the episodes are those of the run's own final evaluation (same env seed, count and
cap), so the returns equal its eval.json. --epsilon E acts epsilon-greedily instead (a uniform random action
with probability E per step, its draws seeded with the env seed): with the run's eval.epsilon and
eval.epsilon_episodes, the returns equal its eval.json's epsilon_eval (DQN's evaluation protocol: 0.05).

Writes RUN_DIR/evaluate/<name>.json (name: seed<S>, the overrides, episodes<N> and max_steps<M> where
they differ from the run's own evaluation, -stochastic, -epsilon<E>: other options never share a file)
and, with --video, RUN_DIR/evaluate/<name>/episode_<i>.gif (or .mp4): one frame per decision with the step, the return
so far and, for spiking models, each layer's firing rate; maze and Pac-Man from above, dmlab first-
person. A bad value stops with one line, `error: ...`, exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from pathlib import Path

from .cli import OneLineParser, checked, positive_int
from .errors import ConfigError
from .extras import MissingExtra, require_extra
from .training.video import EpisodeRecorder, VideoUnavailable


class _Parser(OneLineParser):
    def error(self, message: str):
        super().error(message.replace("RUN_DIR, KEY=VALUE", "RUN_DIR"))  # intermixed parsing names the pairs


_seed = checked(int, lambda v: 0 <= v <= 2**32 - 1, f"an integer in 0..{2**32 - 1}")
_fps = checked(float, lambda v: 0 < v <= 120, "a number in (0, 120]")
_epsilon = checked(float, lambda v: 0 <= v <= 1, "a number in [0, 1]")


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m osfd_torchrl.evaluate", description=__doc__,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a training run's directory")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="env keys to change, e.g. env.max_steps=50")
    p.add_argument("--episodes", type=positive_int, default=None, help="episodes (default: the run's eval.episodes)")
    p.add_argument("--max-steps", type=positive_int, default=None,
                   help="decisions per episode at most (default: the run's eval.max_steps, else the env's limit)")
    p.add_argument("--seed", type=_seed, default=None,
                   help="the env's seed (default: the run's final-evaluation seed, its seed + 10000)")
    p.add_argument("--video", action="store_true", help="write one video per episode")
    p.add_argument("--video-format", choices=("gif", "mp4"), default="gif",
                   help="gif (default; needs nothing more) or mp4 (needs imageio-ffmpeg)")
    p.add_argument("--fps", type=_fps, default=10.0, help="video frames (decisions) per second (default 10)")
    p.add_argument("--stochastic", action="store_true",
                   help="act as in training (epsilon-greedy at the run's final epsilon / sampled actions) "
                        "instead of deterministically")
    p.add_argument("--epsilon", type=_epsilon, default=None, metavar="E",
                   help="act epsilon-greedily: the deterministic action, a uniform random one with probability E "
                        "per step (default episodes: the run's eval.epsilon_episodes where set)")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: RUN_DIR/evaluate)")
    return p


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key or not re.fullmatch(r"[A-Za-z_][\w.]*", key):
            raise ConfigError(f"{pair!r}: an env override is KEY=VALUE, e.g. max_steps=50 or env.task=s_shape")
        out[key] = value
    return out


def result_name(seed: int, overrides: dict[str, str], stochastic: bool = False, episodes: int | None = None,
                max_steps: int | None = None, epsilon: float | None = None) -> str:
    """``seed<S>`` plus every option that changes the result: the overrides, ``episodes<N>`` and
    ``max_steps<M>`` (given where they differ from the run's own evaluation), ``stochastic`` and
    ``epsilon<E>``, in a file-name-safe form; a name cut to its 120 characters ends in a digest of the whole, so two
    evaluations with other options never share a file."""
    parts = [f"seed{seed}"] + [f"{k.removeprefix('env.')}={v}" for k, v in overrides.items()]
    parts += [f"episodes{episodes}"] if episodes is not None else []
    parts += [f"max_steps{max_steps}"] if max_steps is not None else []
    parts += ["stochastic"] if stochastic else []
    parts += [f"epsilon{epsilon:g}"] if epsilon is not None else []
    name = re.sub(r"[^\w.=+-]+", "_", "-".join(parts))
    if len(name) > 120:
        import hashlib

        name = name[:107] + "-" + hashlib.sha256("-".join(parts).encode()).hexdigest()[:12]
    return name


def run(args: argparse.Namespace) -> dict:
    import torch

    from .algorithms.exploration import EpsilonActions
    from .training.evaluate import EVAL_SEED_OFFSET, metered_evaluation
    from .training.load import check_env_fits, load_env, load_policy
    from .training.run_dir import write_text

    overrides = parse_overrides(args.overrides)
    if args.epsilon is not None and args.stochastic:
        raise ConfigError("--epsilon and --stochastic: pick one (epsilon-greedy acts on the deterministic action)")
    policy = load_policy(args.run_dir, deterministic=not args.stochastic)
    cfg = policy.config
    seed = int(cfg.seed) + EVAL_SEED_OFFSET if args.seed is None else args.seed
    env = load_env(args.run_dir, seed=seed, **overrides)
    check_env_fits(policy, env)
    own_episodes = int(cfg.eval.episodes)
    if args.epsilon is not None and int(cfg.eval.get("epsilon_episodes", 0) or 0):
        own_episodes = int(cfg.eval.epsilon_episodes)  # the run's own epsilon-greedy evaluation
    episodes = args.episodes or own_episodes
    max_steps = args.max_steps or cfg.eval.get("max_steps", None)
    out = args.out or args.run_dir / "evaluate"
    own_steps = cfg.eval.get("max_steps", None)
    name = result_name(seed, overrides, args.stochastic,
                       episodes=episodes if episodes != own_episodes else None,
                       max_steps=max_steps if max_steps != own_steps else None, epsilon=args.epsilon)
    torch.set_num_threads(int(cfg.get("threads", 1)))
    recorder = contextlib.nullcontext()
    if args.video:
        require_extra("video", "--video")  # MissingExtra: one line naming the extra
        video_dir = out / name
        try:
            recorder = EpisodeRecorder(env, policy, video_dir, fmt=args.video_format, fps=args.fps, base=out)
        except VideoUnavailable as err:
            print(f"warning: --video: {err}; evaluating without video", file=sys.stderr)
        else:
            for old in video_dir.glob("episode_*.*"):  # a previous evaluation's videos of this name
                old.unlink()
    out.mkdir(parents=True, exist_ok=True)
    acting = policy if args.epsilon is None else EpsilonActions(policy, env.action_spec, args.epsilon)
    with recorder as rec, torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)  # epsilon-greedy draws and a stochastic policy's samples, as training's own evaluation
        result, _ = metered_evaluation(env, acting, episodes, max_steps, recorder=rec, networks=policy.policy)
    env.close()
    label = env_label(cfg, overrides)
    result = {"run_dir": str(args.run_dir), "algo": cfg.algo.name, "model": cfg.model.family, "env": label,
              "seed": seed, "deterministic": not args.stochastic and args.epsilon is None,
              **({"epsilon": args.epsilon} if args.epsilon is not None else {}),
              "max_steps": max_steps, "overrides": overrides,
              "frames": policy.frames, **result}
    path = out / f"{name}.json"
    write_text(path, json.dumps(result, indent=2))
    result["path"] = str(path)
    return result


def env_label(cfg, overrides: dict[str, str]) -> str:
    from .training.load import apply_env_overrides

    return str(apply_env_overrides(cfg, overrides).env.label) if overrides else str(cfg.env.label)


def summary(result: dict) -> str:
    succ = f", success {result['success_rate']:.0%}" if "success_rate" in result else ""
    lengths = result["lengths"]
    energy = result["energy"]["energy_pj_per_decision"] * 1e-3
    videos = f"; {len(result['videos'])} videos" if result.get("videos") else ""
    return (f"{result['algo']}/{result['model']} on {result['env']} (env seed {result['seed']}): "
            f"{result['episodes']} episodes, return {result['mean']:.4g} ± {result['std']:.3g}{succ}, "
            f"length {sum(lengths) / len(lengths):.1f}, {energy:.4g} nJ per decision{videos} -> {result['path']}")


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_intermixed_args(argv)
    try:
        result = run(args)
    except (ConfigError, MissingExtra) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # a read-only run directory, a full disk (RunWriteError included)
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"error: {where}cannot write the result ({err.strerror or err}); --out DIR writes it elsewhere",
              file=sys.stderr)
        return 1
    print(summary(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
