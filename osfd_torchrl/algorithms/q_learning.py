"""DQN, Double DQN and SARSA from TorchRL pieces: QValueModule, EGreedyModule, a replay buffer,
DQNLoss / SARSALoss and a target-network updater. ``QLearner.update(batch)`` is one round of training.

Replay, ``replay.mode``:
- ``single``: transitions with their stored state (the paper's protocol). For a stateful family a
  sample ``[N]`` is replayed as ``[N, 1]`` (N length-1 sequences), because the losses run the core in
  recurrent mode; a stateless family replays ``[N]`` as it is.
The buffer stores only the keys the loss reads (``QLearner.replay_keys``), less ``("next", state)``,
which the loss's online pass recomputes from the stored state before anything reads it.
- ``slices``: ``SliceSampler`` sequences ``[S, L]`` (time last); ``("next", "is_init")`` is OR-ed with
  ``"is_init"`` after sampling (docs/design.md §2) and the first ``burn_in`` steps of every slice only warm
  the state up (masked out of the loss). ``auto`` picks slices for ``drqn`` (TorchRL's LSTMModule
  writes next-state placeholders, so it cannot replay single transitions) and single otherwise.

Device (``make_q_learner(..., device=...)``): the networks, the target parameters, the loss's and the
exploration module's buffers and the replay storage live there. The networks move before the loss is
built: ``DQNLoss`` keeps the module's own ``Parameter`` objects as its online parameters, and moving
the loss afterwards would give it copies the module no longer computes with.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule
from torchrl.modules.utils import get_primers_from_module
from torchrl.objectives import HardUpdate, SoftUpdate

from ..errors import ConfigError
from ..modules import IS_INIT
from .dqn_loss import LeanDQNLoss
from .exploration import FirstMaxQValueModule, QValueEGreedyModule
from .finite import check_batch, check_grad_norm, check_loss
from .optim import clip_grad_norm, make_adam
from .sarsa_loss import SARSALoss


def replay_mode(cfg: DictConfig, family: str) -> str:
    mode = cfg.replay.mode
    if mode == "auto":
        return "slices" if family == "drqn" else "single"
    if mode not in ("single", "slices"):
        raise ConfigError(f"algo.replay.mode={mode}: one of single, slices, auto")
    if family == "drqn" and mode == "single":
        raise ConfigError("model=drqn needs algo.replay.mode=slices: TorchRL's LSTMModule writes next-state "
                          "placeholders, so single transitions cannot give the target network its state")
    return mode


def cast_state(data: TensorDictBase, state_keys: list[str], dtype: torch.dtype) -> TensorDictBase:
    """Cast the recurrent state, root and ``"next"``, in place (fp16 storage in the replay buffer)."""
    for k in state_keys:
        for key in (k, ("next", k)):
            val = data.get(key, None)
            if val is not None:
                data.set(key, val.to(dtype))
    return data


def add_next_action(data: TensorDictBase) -> TensorDictBase:
    """SARSA: ``("next", "action")`` = the action taken at t+1, kept where it exists.

    ``data`` is ``[T]`` or ``[B, T]`` (time last). Terminal steps need no next action; steps cut by
    truncation or by the end of the batch have none and are dropped. Returns a flat ``[M]`` batch.
    """
    action = data.get("action")
    t_dim = data.batch_dims - 1
    nxt = torch.cat([action.narrow(t_dim, 1, action.shape[t_dim] - 1), action.narrow(t_dim, 0, 1)], dim=t_dim)
    data.set(("next", "action"), nxt)
    done = data.get(("next", "done")).squeeze(-1)
    terminated = data.get(("next", "terminated")).squeeze(-1)
    last = torch.zeros_like(done)
    last.select(t_dim, -1).fill_(True)
    keep = terminated | (~done & ~last)
    return data[keep]


@dataclass
class QLearner:
    qnet: TensorDictSequential  # network + FirstMaxQValueModule (greedy: the evaluation policy)
    policy: TensorDictSequential  # network + QValueEGreedyModule (collection)
    explore: EGreedyModule
    loss: torch.nn.Module
    updater: HardUpdate | SoftUpdate
    optim: torch.optim.Optimizer
    buffer: TensorDictReplayBuffer
    cfg: DictConfig
    mode: str
    state_keys: list[str]
    updates: int = 0
    _pending: float = 0.0
    check_finite: bool = False  # NaN/inf guard (algorithms.finite); the training entry point turns it on

    def __post_init__(self) -> None:
        self.trainable = [p for p in self.loss.parameters() if p.requires_grad]
        # plain values: DictConfig attribute reads cost microseconds each, several per update
        cfg = self.cfg
        self.sarsa, self.half_state = cfg.name == "sarsa", bool(cfg.replay.half_state)
        self.burn_in, self.batch_size = int(cfg.replay.burn_in), int(cfg.batch_size)
        self.init_random_frames, self.train_every = int(cfg.init_random_frames), float(cfg.train_every)
        self.max_grad_norm = float(cfg.max_grad_norm)
        self.reward_scale = float(cfg.get("reward_scale", 1.0))
        length = int(cfg.replay.slice_len)  # slices: whole slices per minibatch
        self.minibatch_rows = self.batch_size if self.mode == "single" else max(self.batch_size // length, 1) * length
        # ("next", state) is never read from replay: both losses run the online network on the root
        # first, which writes ("next", state) from the stored state (tests/test_dqn_loss.py); storing
        # it would double a spiking network's bytes per transition and its sampling cost
        recomputed = {("next", k) for k in self.state_keys}
        keys = [k for k in self.loss.in_keys if k not in recomputed]
        if self.mode == "slices":
            keys.append(("collector", "traj_ids"))
        self.replay_keys = list(dict.fromkeys(keys))

    @property
    def eval_policy(self):
        return self.qnet

    @property
    def stochastic_policy(self):
        return self.policy  # epsilon-greedy at the epsilon it has reached

    @property
    def core_prefixes(self) -> tuple[str, ...]:
        return ("",)

    def replay_item_bytes(self, env) -> int:
        """Bytes one stored transition takes in the replay buffer: its ``replay_keys`` as the policy writes
        them (one fake step of ``env`` acted on, the random state put back), float16 states with
        ``replay.half_state``, and the buffer's own int64 index: what ``algo.buffer_size`` items reserve
        once the storage is first written."""
        fake = env.fake_tensordict()
        fake = fake.reshape(-1)[:1] if fake.batch_dims else fake.unsqueeze(0)
        primer = get_primers_from_module(self.policy, warn=False)
        if primer is not None:
            for name, spec in primer.primers.items():
                fake.set(name, spec.zero().unsqueeze(0).to(fake.device))
        with torch.random.fork_rng(devices=[]), torch.no_grad():
            acted = self.policy(fake.clone())
        total = 8  # the buffer's own index
        for key in self.replay_keys:
            name = key[-1] if isinstance(key, tuple) else key
            t = acted.get(key, None)
            if t is None:  # ("collector", "traj_ids"): one int64
                total += 8
                continue
            size = 2 if (self.half_state and name in self.state_keys) else t.element_size()
            total += t[0].numel() * size
        return total

    def _store(self, data: TensorDictBase) -> None:
        if self.sarsa:
            data = add_next_action(data)
        # one flat stream of only the keys the loss (and the slice sampler) reads; the caller's batch
        # stays as it is. A batched env's [B, T] rows go in one after the other; slices still keep to
        # one trajectory, since SliceSampler cuts where ("collector", "traj_ids") changes and every
        # env's trajectories have their own ids
        data = data.reshape(-1).select(*self.replay_keys, strict=False)
        if self.reward_scale != 1.0:  # a new entry in the selection: the collected batch keeps the score
            data.set(("next", "reward"), data.get(("next", "reward")) * self.reward_scale)
        if self.half_state:
            cast_state(data, self.state_keys, torch.float16)
        self.buffer.extend(data)

    def _sample(self, updates: int = 1) -> TensorDictBase:
        """``updates`` minibatches in one buffer call, stacked on a leading dim when ``updates > 1``.

        Uniform sampling with replacement from a buffer that the updates do not change, so drawing a
        round's minibatches together is drawing them one by one, without the per-call overhead.
        """
        sample = self.buffer.sample(self.minibatch_rows * updates)
        if self.half_state:
            cast_state(sample, self.state_keys, torch.float32)
        if self.mode == "single":  # stateless families need no time dim (recurrent mode reads none)
            sample = sample.unsqueeze(-1) if self.state_keys else sample
        else:
            # slices [S, L]: cut the next-state pass at slice starts and episode starts; burn-in
            sample.set(("next", IS_INIT), sample.get(("next", IS_INIT)) | sample.get(IS_INIT))
            mask = sample.get(("collector", "mask"), None)
            burn = torch.ones(sample.shape, dtype=torch.bool, device=sample.device)
            burn[..., : self.burn_in] = False
            sample.set(("collector", "mask"), burn if mask is None else mask & burn)
        return sample if updates == 1 else sample.reshape(updates, -1, *sample.shape[1:])

    def _minibatches(self, updates: int, chunk: int = 64):
        """``updates`` minibatches, drawn ``chunk`` at a time."""
        while updates > 0:
            n = min(updates, chunk)
            updates -= n
            yield from ((self._sample(),) if n == 1 else self._sample(n).unbind(0))

    def update(self, data: TensorDictBase, frames: int) -> dict[str, float]:
        """Store the batch, then the gradient updates its frames pay for (``train_every``)."""
        if self.check_finite:
            check_batch(data, frames)
        self._store(data)
        anneal_epsilon(self.explore, data.numel())
        out: dict[str, float] = {"epsilon": float(self.explore.eps)}
        if frames < self.init_random_frames or len(self.buffer) < self.batch_size:
            return out
        self._pending += data.numel() / self.train_every
        updates = int(self._pending)
        self._pending -= updates
        losses = []
        for sample in self._minibatches(updates):
            loss = self.loss(sample)["loss"]
            if self.check_finite:
                check_loss({"loss": loss}, self.updates + 1, frames)
            self.optim.zero_grad()
            loss.backward()
            norm = clip_grad_norm(self.trainable, self.max_grad_norm)
            if self.check_finite:
                check_grad_norm(norm, self.updates + 1, frames)
            self.optim.step()
            self.updater.step()
            self.updates += 1
            losses.append(loss.detach())
        if losses:
            out["loss"] = torch.stack(losses).mean().item()
        return out

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optim": self.optim.state_dict(), "explore": self.explore.state_dict(),
                "updates": self.updates, "pending": self._pending, "updater": getattr(self.updater, "counter", 0)}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optim.load_state_dict(state["optim"])
        self.explore.load_state_dict(state["explore"])
        self.updates, self._pending = state["updates"], state["pending"]
        if hasattr(self.updater, "counter"):
            self.updater.counter = state["updater"]


def anneal_epsilon(explore: EGreedyModule, frames: int) -> None:
    """``explore.step(frames)`` as one operation. TorchRL's step runs its linear decay once per frame
    in a Python loop (three tensor ops a frame, ~4% of a batched maze frame); the decay is linear, so
    ``frames`` steps are one subtraction, clamped at eps_end (the loop's float32 steps drift from the
    exact schedule by up to ~1e-4 over a decay; this stays on it)."""
    with torch.no_grad():
        drop = frames * (explore.eps_init - explore.eps_end) / explore.annealing_num_steps
        explore.eps.copy_(torch.maximum(explore.eps_end, explore.eps - drop))


def make_q_learner(cfg: DictConfig, net: torch.nn.Module, action_spec, state_keys: list[str],
                   family: str, *, check_finite: bool = False, device: torch.device | str = "cpu") -> QLearner:
    """Build DQN (``cfg.double`` for Double DQN) or SARSA (``cfg.name == "sarsa"``) around ``net``.

    ``check_finite``: stop with a ``NonFiniteError`` at a NaN/inf in a batch, a loss or a gradient norm.
    ``device``: where ``net`` (moved there first), the losses, the exploration and the replay storage live.
    """
    mode = replay_mode(cfg, family)
    device = torch.device(device)
    net = net.to(device)  # before the loss is built (see the module docstring)
    action_spec = action_spec.to(device)  # EGreedyModule draws its random actions from the spec
    qnet = TensorDictSequential(net, FirstMaxQValueModule(spec=action_spec))
    # collection: the network, then qnet's greedy action (the first maximal at a tie) and EGreedyModule's
    # exploration in one module (algorithms/exploration.py: the same actions, without two modules' plumbing)
    explore = QValueEGreedyModule(action_spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end,
                                  annealing_num_steps=cfg.eps_decay_frames)
    policy = TensorDictSequential(net, explore)
    if cfg.name == "sarsa":
        loss = SARSALoss(qnet, gamma=cfg.gamma, loss_function=cfg.loss, delay_value=True)
    else:
        loss = LeanDQNLoss(qnet, action_space=action_spec, delay_value=True, double_dqn=bool(cfg.double),
                           loss_function=cfg.loss)
        loss.make_value_estimator(gamma=cfg.gamma)
    loss.to(device)  # what is not the network's yet: the value estimator's and SARSA's gamma
    explore.to(device)
    if cfg.target_update == "hard":
        updater = HardUpdate(loss, value_network_update_interval=cfg.hard_update_interval)
    elif cfg.target_update == "soft":
        updater = SoftUpdate(loss, tau=cfg.soft_update_tau)
    else:
        raise ConfigError(f"algo.target_update={cfg.target_update}: one of hard, soft")
    optim = make_adam(loss.parameters(), lr=cfg.lr)
    # minibatch sizes are given per draw (QLearner.minibatch_rows x the round's updates)
    storage = LazyTensorStorage(cfg.buffer_size, device=device)
    if mode == "single":
        buffer = TensorDictReplayBuffer(storage=storage)
    else:
        length = cfg.replay.slice_len
        sampler = SliceSampler(slice_len=length, traj_key=("collector", "traj_ids"), strict_length=False,
                               output_layout="batch_time")
        buffer = TensorDictReplayBuffer(storage=storage, sampler=sampler)
    return QLearner(qnet, policy, explore, loss, updater, optim, buffer, cfg, mode, state_keys,
                    check_finite=check_finite)
