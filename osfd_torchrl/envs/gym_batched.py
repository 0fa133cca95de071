"""Gymnasium envs with a float32 ``Box`` observation and a ``Discrete`` action (CartPole, Acrobot, ...)
as one native TorchRL env: ``batch_size=[num_envs]``, partial resets, and ``is_init``, ``step_count``
and ``episode_reward`` written by the env itself (what ``InitTracker``, ``StepCounter`` and
``RewardSum`` write), so no transform runs per step.

The same observations, one-hot actions, rewards and flags as ``GymEnv(env_id)`` with those three
transforms (tests/test_env_registry.py drives both with the same actions): sub-env ``i`` is seeded
``seed + i`` the way ``GymEnv.set_seed`` seeds (one ``reset(seed=...)`` at construction, unseeded
resets after it), episodes end by the env's own termination or its ``TimeLimit``.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase

from .actions import not_one_hot
from .native import counter_specs, done_spec


def covered(observation_space, action_space) -> bool:
    """The spaces this env covers: a float32 ``Box`` observation, a ``Discrete`` action from 0."""
    import gymnasium as gym

    return (isinstance(observation_space, gym.spaces.Box) and observation_space.dtype == np.float32
            and isinstance(action_space, gym.spaces.Discrete) and int(action_space.start) == 0)


def supports(env_id: str, options: dict) -> bool:
    """Whether ``env_id`` has the spaces this env covers (else the caller keeps ``GymEnv``)."""
    import gymnasium as gym

    probe = gym.make(env_id, **options)
    try:
        return covered(probe.observation_space, probe.action_space)
    finally:
        probe.close()


class BatchedGymEnv(EnvBase):
    """Args: env_id, num_envs, seed, device, and keyword options passed to ``gymnasium.make``."""

    batch_locked = True

    def __init__(self, env_id: str, *, num_envs: int = 1, seed: int | None = None, device: str = "cpu",
                 **options) -> None:
        import gymnasium as gym

        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.envs = [gym.make(env_id, **options) for _ in range(int(num_envs))]
        space, actions = self.envs[0].observation_space, self.envs[0].action_space
        if not covered(space, actions):
            raise ValueError(f"{env_id}: BatchedGymEnv needs a float32 Box observation and a Discrete action "
                             f"space starting at 0, got {space} and {actions}")
        self.n_actions = int(actions.n)
        self.steps = np.zeros(int(num_envs), dtype=np.int64)
        self.returns = np.zeros(int(num_envs), dtype=np.float32)
        self.obs = np.zeros((int(num_envs), *space.shape), dtype=np.float32)
        B = self.batch_size
        low = torch.as_tensor(np.broadcast_to(space.low, (*B, *space.shape)).copy())
        high = torch.as_tensor(np.broadcast_to(space.high, (*B, *space.shape)).copy())
        self.observation_spec = Composite(
            observation=Bounded(low, high, (*B, *space.shape), dtype=torch.float32, device=device),
            **counter_specs(B, device), shape=B, device=device,
        )
        self.action_spec = OneHot(self.n_actions, (*B, self.n_actions), device=device)
        self.reward_spec = Unbounded((*B, 1), device=device)
        self.done_spec = done_spec(B, device)
        self._set_seed(seed)

    @property
    def _env(self):
        """The first gymnasium env, where ``GymEnv`` keeps its one (code that inspects it finds it)."""
        return self.envs[0]

    def _set_seed(self, seed: int | None):
        if seed is not None:  # as GymEnv.set_seed: a seeded reset now, unseeded resets after it
            for i, env in enumerate(self.envs):
                env.reset(seed=int(seed) + i)
        return seed

    def _counters(self, init: bool) -> dict[str, torch.Tensor]:
        dev = self.device
        return {"is_init": torch.full((*self.batch_size, 1), init, dtype=torch.bool, device=dev),
                "step_count": torch.from_numpy(self.steps.copy()).to(dev).unsqueeze(-1),
                "episode_reward": torch.from_numpy(self.returns.copy()).to(dev).unsqueeze(-1)}

    def _flags(self, term: np.ndarray, trunc: np.ndarray) -> dict[str, torch.Tensor]:
        t = torch.from_numpy(term).to(self.device).unsqueeze(-1)
        u = torch.from_numpy(trunc).to(self.device).unsqueeze(-1)
        return {"terminated": t, "truncated": u, "done": t | u}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        for i, env in enumerate(self.envs):
            if mask is None or mask[i]:
                self.obs[i] = env.reset()[0]
                self.steps[i] = 0
                self.returns[i] = 0.0
        zeros = np.zeros(self.batch_size[0], dtype=bool)
        return TensorDict({"observation": torch.from_numpy(self.obs.copy()).to(self.device),
                           **self._flags(zeros, zeros), **self._counters(True)}, self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        n = self.n_actions
        if tuple(action.shape) != tuple(self.action_spec.shape) or not (action.sum(-1) == 1).all():
            raise ValueError(f"action must be one-hot over {n} actions with shape {tuple(self.action_spec.shape)}, "
                             f"got shape {tuple(action.shape)}{not_one_hot(action)}")
        a = action.to(torch.uint8).argmax(-1).cpu().numpy()
        B = self.batch_size[0]
        reward = np.zeros(B, dtype=np.float32)
        term, trunc = np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)
        for i, env in enumerate(self.envs):
            self.obs[i], reward[i], term[i], trunc[i], _ = env.step(int(a[i]))
        self.steps += 1
        self.returns += reward
        return TensorDict({"observation": torch.from_numpy(self.obs.copy()).to(self.device),
                           "reward": torch.from_numpy(reward).to(self.device).unsqueeze(-1),
                           **self._flags(term, trunc), **self._counters(False)}, self.batch_size, device=self.device)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in self.envs:
            env.close()
        super().close(raise_if_closed=raise_if_closed)
