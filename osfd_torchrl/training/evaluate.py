"""Deterministic evaluation of a policy over whole episodes (docs/design.md §5).

``evaluate`` runs the episodes; ``metered_evaluation`` runs them under an ``EnergyMeter`` and adds the
energy they cost, as the training's final evaluation does. Both are what ``python -m
osfd_torchrl.evaluate`` runs on a loaded policy; given an ``EpisodeRecorder`` (``training/video.py``) they
also write one video per episode. The env steps on its own device (the CPU for this project's envs);
a policy on another device (``device=cuda``) gets each step's tensordict moved there and its actions
moved back (``env.rollout(..., auto_cast_to_device=True)``).
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
from pathlib import Path

import torch
from torchrl.data import Categorical, OneHot
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules.utils import get_primers_from_module

from ..algorithms.exploration import EpsilonActions
from ..energy import EnergyMeter
from ..modules.diagnostics import find_cores, layer_activity
from .video import EpisodeRecorder, VideoUnavailable

EVAL_SEED_OFFSET = 10_000  # the final evaluation's env is seeded with the run's seed + this
CURVE_SEED_OFFSET = 20_000  # ... and the evaluations during training (eval.interval) with seed + this


def policy_device(policy) -> torch.device | None:
    """The device of ``policy``'s first parameter (None for a policy without parameters)."""
    params = getattr(policy, "parameters", None)
    first = next(iter(params()), None) if callable(params) else None
    return None if first is None else first.device


def taken_actions(env, data) -> tuple[torch.Tensor, int] | None:
    """The action indices of the rollout ``data`` (int64, flattened in ``data``'s order: every env of a
    batch, step by step) and the number of actions, for an env with one discrete action (one-hot or an
    index); None for any other action space (continuous, multi-discrete: those specs are other classes,
    so the exact type is checked, not ``isinstance``)."""
    spec, action = env.action_spec, data[env.action_key]
    if type(spec) is OneHot:
        return action.reshape(-1, spec.shape[-1]).to(torch.int64).argmax(-1).cpu(), int(spec.shape[-1])
    if type(spec) is Categorical:
        return action.reshape(-1).to(torch.int64).cpu(), int(spec.n)
    return None


TRACE_STEPS = 200  # steps of the first episode kept as the per-layer tau / firing trace
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def _core_names(policy) -> list[tuple[str, object]]:
    """The LIF cores of a policy, each with its name in the results (``"lif"``, ``"actor"``: the state prefix)."""

    if not isinstance(policy, torch.nn.Module):
        return []
    seen, out = set(), []
    for core in find_cores(policy):
        if id(core) not in seen:
            seen.add(id(core))
            out.append((core.state_prefix, core))
    return out


def layer_summary(per_episode: list[list[dict[str, torch.Tensor]]]) -> dict:
    """Per LIF layer, tau's quantiles and mean and the firing rate's mean over every step of every episode,
    and the first episode's first ``TRACE_STEPS`` steps of both (``trace_tau``, ``trace_rate``)."""
    out = {}
    for i in range(len(per_episode[0])):
        layer = {}
        for key in ("tau", "rate"):
            steps = [ep[i][key] for ep in per_episode if key in ep[i]]
            if not steps:
                continue
            every = torch.cat(steps).float()
            layer[f"{key}_mean"] = round(every.mean().item(), 4)
            if key == "tau":
                q = torch.quantile(every, torch.tensor(QUANTILES))
                layer["tau_quantiles"] = {f"q{int(p * 100):02d}": round(v, 4) for p, v in zip(QUANTILES, q.tolist())}
            layer[f"trace_{key}"] = [round(v, 3) for v in steps[0][:TRACE_STEPS].tolist()]
        out[f"l{i}"] = layer
    return out


def evaluate(env, policy, episodes: int, max_steps: int | None = None, *, recorder=None) -> dict:
    """Mean, std and per-episode returns (and success where the env reports it) of ``episodes`` runs; for
    a discrete action, how often the policy took each action over them (``action_counts``, every env of
    a batched env counted), the most frequent action's share of all steps (``top_action_share``; 1.0:
    the same action at every step) and a digest of the whole action sequence (``actions_sha256``, 16 hex
    digits: two evaluations on one seed act alike at every step exactly when theirs are equal). For a
    spiking policy, ``layers``: per core and LIF layer, tau's quantiles and the firing rate over every step
    (each step replayed from the state it acted in), with the first episode's trace (``layer_summary``).

    ``recorder``: an ``EpisodeRecorder`` that records every episode (``result["videos"]`` lists the files).
    """
    out, rollouts = _episodes(env, policy, episodes, max_steps, recorder)
    return _with_layers(out, policy, rollouts)


def _with_layers(out: dict, policy, rollouts: list) -> dict:
    """``out`` with ``layers`` (``layer_summary`` per core) where ``policy`` has LIF cores; run outside any
    ``EnergyMeter``: the replay is a diagnostic, not a decision."""
    cores = _core_names(policy)
    if cores and rollouts:
        device = policy_device(policy)
        with torch.no_grad():
            out["layers"] = {name: layer_summary([layer_activity(core, d.reshape(-1).to(device)) for d in rollouts])
                             for name, core in cores}
    return out


def _episodes(env, policy, episodes: int, max_steps: int | None, recorder) -> tuple[dict, list]:
    """``evaluate``'s episodes: its result without ``layers``, and the rollouts of a spiking policy."""
    # a policy that is not a module (TorchRL's RandomPolicy: the study's random baseline) carries no state
    primer = get_primers_from_module(policy, warn=False) if isinstance(policy, torch.nn.Module) else None
    if primer is not None:
        env.append_transform(primer)
    cap = max_steps or 100_000
    device = policy_device(policy)
    cast = device is not None and device != (env.device or torch.device("cpu"))  # e.g. a cuda policy, a cpu env
    returns, successes, lengths, actions, n_actions = [], [], [], [], 0
    spiking = bool(_core_names(policy))
    rollouts = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            acting = policy if recorder is None else recorder.watch(policy)
            data = env.rollout(cap, acting, break_when_any_done=True, auto_cast_to_device=cast)
            if recorder is not None:
                recorder.finish(data)
            if spiking:
                rollouts.append(data)
            returns.append(float(data["next", "reward"].sum()))
            lengths.append(int(data.shape[-1]))
            taken = taken_actions(env, data)
            if taken is not None:
                actions.append(taken[0])
                n_actions = taken[1]
            if ("next", "success") in data.keys(True):
                successes.append(bool(data["next", "success"].reshape(-1, data.shape[-1])[..., -1].any()))
    t = torch.tensor(returns)
    out = {"episodes": episodes, "mean": t.mean().item(), "std": t.std(unbiased=False).item(),
           "returns": returns, "lengths": lengths}
    if successes:
        out["success_rate"] = sum(successes) / len(successes)
        out["successes"] = successes
    if actions and sum(a.numel() for a in actions) > 0:
        every = torch.cat(actions)
        counts = torch.bincount(every, minlength=n_actions)
        out["action_counts"] = counts.tolist()
        out["top_action_share"] = int(counts.max()) / every.numel()
        out["actions_sha256"] = hashlib.sha256(every.numpy().tobytes()).hexdigest()[:16]
    if recorder is not None:
        out["videos"] = list(recorder.videos)
    return out, rollouts


def epsilon_evaluation(env, policy, episodes: int, epsilon: float, seed: int, max_steps: int | None = None) -> dict:
    """``episodes`` episodes of ``policy`` acting epsilon-greedily (``EpsilonActions``: a uniform random action
    with probability ``epsilon`` per step), its random draws seeded with ``seed`` and the global RNGs put back
    afterwards; the result as ``evaluate``'s (no ``layers``) with ``epsilon`` added."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        out, _ = _episodes(env, EpsilonActions(policy, env.action_spec, epsilon), episodes, max_steps, None)
    return {"epsilon": float(epsilon), **out}


def energy_summary(meter, episodes: int) -> dict:
    """``meter.summary()`` with the energy per episode added (µJ)."""
    energy = meter.summary()
    energy["energy_uj_per_episode"] = (energy["energy_pj_per_decision"] * 1e-6 * energy["decisions"]
                                       / max(episodes, 1))
    return energy


def metered_evaluation(env, policy, episodes: int, max_steps: int | None = None, *, recorder=None,
                       networks: torch.nn.Module | None = None) -> tuple[dict, dict]:
    """``evaluate`` under an ``EnergyMeter`` on ``networks`` (default ``policy``; a ``LoadedPolicy``'s
    ``.policy`` names the layers as the training's evaluation does): (result with ``"energy"``, the
    sampled membranes per layer)."""

    with EnergyMeter(policy if networks is None else networks) as meter:
        result, rollouts = _episodes(env, policy, episodes, max_steps, recorder)
    result["energy"] = energy_summary(meter, result["episodes"])
    return _with_layers(result, policy, rollouts), meter.membranes()


def video_recorder(cfg, env, policy, run_dir: Path):
    """``eval.video=true``: an ``EpisodeRecorder`` writing ``<run_dir>/videos/episode_<i>.gif`` (a context
    manager; it removes its hooks on exit); otherwise, or for an env without frames (a warning), a
    ``nullcontext`` whose value is None."""
    if not cfg.eval.get("video", False):
        return contextlib.nullcontext()
    try:
        return EpisodeRecorder(env, policy, Path(run_dir) / "videos", base=run_dir)
    except VideoUnavailable as err:
        print(f"warning: eval.video=true: {err}; no video written", file=sys.stderr)
        return contextlib.nullcontext()
