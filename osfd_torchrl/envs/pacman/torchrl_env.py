"""Pac-Man as a native TorchRL env over the batched engine: ``batch_size=[num_envs]``, partial resets.

Same observations, actions (one-hot over North, South, East, West, Stop), rewards and limits as the
gymnasium ``PacmanEnv``; ``success`` (a win) is written at every step, and so are ``is_init``,
``step_count`` and ``episode_reward`` (what TorchRL's ``InitTracker``, ``StepCounter`` and ``RewardSum``
would write), so the env needs no transform per step. This is the fast path the
training code uses; ``PacmanEnv`` on the per-step rules stays as the reference.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase

from ..actions import not_one_hot
from ..native import counter_specs, done_spec, flag_spec
from ..window import check_radius
from .batched import BatchedPacman
from .layout import load_layout
from .observe import check_noise, observe


class PacmanTorchEnv(EnvBase):
    """Args: layout, num_envs, radius (1..4 or None), noise, ghost_policy, max_steps, seed."""

    batch_locked = True

    def __init__(self, layout: str = "mediumClassic", *, num_envs: int = 1, radius: int | None = 1,
                 noise: float = 0.0, ghost_policy: str = "random", max_steps: int = 500,
                 seed: int | None = None, device: str = "cpu") -> None:
        check_radius(radius)
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.layout = load_layout(layout)
        self.radius, self.noise, self.max_steps = radius, check_noise(noise), int(max_steps)
        self.engine = BatchedPacman(self.layout, int(num_envs), ghost_policy)
        self.steps = np.zeros(int(num_envs), dtype=np.int64)
        self.returns = np.zeros(int(num_envs), dtype=np.float32)
        B = self.batch_size
        side = None if radius is None else 2 * radius + 1
        shape = (6, self.layout.height, self.layout.width) if radius is None else (6, side, side)
        self.observation_spec = Composite(
            observation=Bounded(0.0, 1.0, (*B, *shape), dtype=torch.float32, device=device),
            success=flag_spec(B, device), **counter_specs(B, device), shape=B, device=device,
        )
        self.action_spec = OneHot(5, (*B, 5), device=device)
        self.reward_spec = Unbounded((*B, 1), device=device)
        self.done_spec = done_spec(B, device)
        self._set_seed(seed)

    def _set_seed(self, seed: int | None):
        self.rng = np.random.default_rng(seed)
        return seed

    def _observation(self) -> torch.Tensor:
        e = self.engine
        obs = observe(e.walls, e.food, e.capsules, e.pacman, e.ghost_cells(), e.gscared, self.radius,
                      self.noise, self.rng)
        return torch.from_numpy(obs).to(self.device)

    def _flags(self, over, truncated) -> TensorDict:
        dev = self.device
        term = torch.from_numpy(over).to(dev).unsqueeze(-1)
        trunc = torch.from_numpy(truncated).to(dev).unsqueeze(-1)
        return term, trunc, term | trunc

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        self.engine.reset(mask)
        rows = slice(None) if mask is None else mask
        self.steps[rows] = 0
        self.returns[rows] = 0.0
        zeros = np.zeros(self.batch_size[0], dtype=bool)
        term, trunc, done = self._flags(zeros, zeros)
        return TensorDict({"observation": self._observation(), "success": term.clone(),
                           "done": done, "terminated": term, "truncated": trunc, **self._counters(True)},
                          self.batch_size, device=self.device)

    def _counters(self, init: bool) -> dict[str, torch.Tensor]:
        """``is_init``, ``step_count``, ``episode_reward`` of every board (fresh tensors: the collector keeps them)."""
        dev = self.device
        return {"is_init": torch.full((*self.batch_size, 1), init, dtype=torch.bool, device=dev),
                "step_count": torch.from_numpy(self.steps.copy()).to(dev).unsqueeze(-1),
                "episode_reward": torch.from_numpy(self.returns.copy()).to(dev).unsqueeze(-1)}

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        if action.shape[-1] != 5 or not ((action == 0) | (action == 1)).all() or not (action.sum(-1) == 1).all():
            raise ValueError(f"action must be one-hot over 5 moves with shape {tuple(self.action_spec.shape)}, "
                             f"got shape {tuple(action.shape)}{not_one_hot(action)}")
        a = action.to(torch.uint8).argmax(-1).cpu().numpy()
        u = self.rng.random((self.engine.B, self.engine.G))
        playing = ~(self.engine.win | self.engine.lose)
        delta, over = self.engine.step(a, u)
        self.steps += playing  # a finished board (not yet reset) counts no more steps
        self.returns += delta.astype(np.float32)
        truncated = ~over & (self.steps >= self.max_steps)
        term, trunc, done = self._flags(over, truncated)
        return TensorDict({
            "observation": self._observation(),
            "reward": torch.from_numpy(delta.astype(np.float32)).to(self.device).unsqueeze(-1),
            "success": torch.from_numpy(self.engine.win.copy()).to(self.device).unsqueeze(-1),
            "done": done, "terminated": term, "truncated": trunc, **self._counters(False),
        }, self.batch_size, device=self.device)
