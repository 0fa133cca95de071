"""Deterministic evaluation of a policy over whole episodes."""

from __future__ import annotations

import torch
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules.utils import get_primers_from_module


def evaluate(env, policy, episodes: int, max_steps: int | None = None) -> dict:
    """Mean, std and per-episode returns (and success where the env reports it) of ``episodes`` runs."""
    primer = get_primers_from_module(policy, warn=False)
    if primer is not None:
        env.append_transform(primer)
    cap = max_steps or 100_000
    returns, successes, lengths = [], [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            data = env.rollout(cap, policy, break_when_any_done=True)
            returns.append(float(data["next", "reward"].sum()))
            lengths.append(int(data.shape[-1]))
            if ("next", "success") in data.keys(True):
                successes.append(bool(data["next", "success"].reshape(-1, data.shape[-1])[..., -1].any()))
    t = torch.tensor(returns)
    out = {"episodes": episodes, "mean": t.mean().item(), "std": t.std(unbiased=False).item(),
           "returns": returns, "lengths": lengths}
    if successes:
        out["success_rate"] = sum(successes) / len(successes)
        out["successes"] = successes
    return out
