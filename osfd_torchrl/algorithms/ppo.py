"""PPO from TorchRL pieces: ProbabilisticActor + critic, GAE (vectorized; vmap off, see below) and ClipPPOLoss.

Batches are ``[num_envs, T]``; the collection policy runs actor and critic together, so both cores'
states are stored with every step. Two minibatch schemes (``algo.minibatch``):

- ``transitions`` (``auto`` picks it except for drqn; the paper's protocol, its algorithm 1):
  shuffled single steps replayed as ``[n, 1]`` from their stored state; GAE runs the critic in
  step mode on the stored states. No backpropagation through time, so a stateful network costs
  about what an ANN does.
- ``rows``: whole rows ``[rows, T]`` in recurrent mode (GAE in recurrent mode too): gradients flow
  through the membrane along the sequence (BPTT), several times slower for stateful networks.

Either way the recomputed log-probabilities equal the collected ones before the first update.

Device (``make_ppo_learner(..., device=...)``): both networks move there before the losses are built
(they keep the modules' own parameters), then the value estimator's and the loss's buffers.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.modules import OneHotCategorical, ProbabilisticActor, TanhNormal, set_recurrent_mode
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..errors import ConfigError
from .finite import check_batch, check_grad_norm, check_loss
from .optim import clip_grad_norm, make_adam

LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")  # what ClipPPOLoss writes and the update sums


def minibatch_scheme(cfg: DictConfig, family: str) -> str:
    """``algo.minibatch`` resolved for ``family`` (``auto``: rows for drqn, transitions otherwise)."""
    if cfg.minibatch not in ("transitions", "rows", "auto"):
        raise ConfigError(f"algo.minibatch={cfg.minibatch}: one of transitions, rows, auto")
    minibatch = ("rows" if family == "drqn" else "transitions") if cfg.minibatch == "auto" else cfg.minibatch
    if minibatch == "transitions" and family == "drqn":
        raise ConfigError("model=drqn with PPO needs algo.minibatch=rows: TorchRL's LSTMModule writes next-state "
                          "placeholders, so single stored steps cannot be replayed")
    return minibatch


@dataclass
class PPOLearner:
    actor: ProbabilisticActor
    critic: torch.nn.Module
    policy: TensorDictSequential
    gae: GAE
    loss: ClipPPOLoss
    optim: torch.optim.Optimizer
    cfg: DictConfig
    minibatch: str = "transitions"
    updates: int = 0
    check_finite: bool = False  # NaN/inf guard (algorithms.finite); the training entry point turns it on

    @property
    def eval_policy(self):
        return self.actor

    @property
    def stochastic_policy(self):
        return self.actor  # sampling its distribution (under ExplorationType.RANDOM); the critic is not needed

    @property
    def core_prefixes(self) -> tuple[str, ...]:
        return ("actor_", "critic_")

    def __post_init__(self) -> None:
        self.trainable = [p for p in self.loss.parameters() if p.requires_grad]  # once, not per update
        self.max_grad_norm = float(self.cfg.max_grad_norm)

    def _minibatches(self, data: TensorDictBase):
        """One epoch's minibatches: a random permutation of the batch's rows (``rows``) or steps
        (``transitions``, each ``[n, 1]``: n sequences of one step, from stored state), cut in order.

        The loss reads no ``"next"`` entry once GAE has written the advantage and value target, so the
        epoch's batch leaves it out (half of a stateful network's bytes) and is gathered in one
        permuted copy; the minibatches are views of it, the same samples as gathering each alone.
        """
        rows = self.minibatch == "rows"
        pool = data.exclude("next") if rows else data.exclude("next").reshape(-1)
        size = self.cfg.minibatch_rows if rows else self.cfg.minibatch_size
        for batch in pool[torch.randperm(pool.shape[0])].split(size, 0):
            yield batch if rows else batch.unsqueeze(-1)

    def update(self, data: TensorDictBase, frames: int) -> dict[str, float]:
        if self.check_finite:
            check_batch(data, frames)
        data = data.exclude("state_value", ("next", "state_value"))
        stats = {"loss_objective": [], "loss_critic": [], "entropy": [], "clip_fraction": []}
        rows = self.minibatch == "rows"  # GAE and the loss in recurrent mode: rows train through time (BPTT)
        for _ in range(self.cfg.epochs):
            with torch.no_grad(), set_recurrent_mode(rows):
                self.gae(data)
            for batch in self._minibatches(data):
                with set_recurrent_mode(rows):
                    out = self.loss(batch)
                total = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                if self.check_finite:
                    check_loss({k: out[k] for k in LOSS_TERMS if k in out.keys()}, self.updates + 1, frames)
                self.optim.zero_grad()
                total.backward()
                norm = clip_grad_norm(self.trainable, self.max_grad_norm)
                if self.check_finite:
                    check_grad_norm(norm, self.updates + 1, frames)
                self.optim.step()
                self.updates += 1
                for k in stats:
                    if k in out.keys():
                        stats[k].append(out[k].detach())
        res = {k: torch.stack(v).mean().item() for k, v in stats.items() if v}
        res["loss"] = res.get("loss_objective", 0.0) + res.get("loss_critic", 0.0)
        return res

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optim": self.optim.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optim.load_state_dict(state["optim"])
        self.updates = state["updates"]


def make_ppo_learner(cfg: DictConfig, actor_net: torch.nn.Module, critic: torch.nn.Module, action_spec,
                     continuous: bool, family: str, *, check_finite: bool = False,
                     device: torch.device | str = "cpu") -> PPOLearner:
    """``actor_net`` writes ``logits`` (discrete) or ``params`` (2 x action dims, continuous).

    ``check_finite``: stop with a ``NonFiniteError`` at a NaN/inf in a batch, a loss or a gradient norm.
    ``device``: where both networks (moved there first), the value estimator and the loss live.
    """
    minibatch = minibatch_scheme(cfg, family)
    device = torch.device(device)
    actor_net, critic = actor_net.to(device), critic.to(device)
    action_spec = action_spec.to(device)  # the TanhNormal bounds and the actor's spec
    if continuous:
        head = TensorDictSequential(actor_net, TensorDictModule(NormalParamExtractor(), ["params"], ["loc", "scale"]))
        actor = ProbabilisticActor(head, in_keys=["loc", "scale"], spec=action_spec, distribution_class=TanhNormal,
                                   distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
                                   return_log_prob=True)
    else:
        actor = ProbabilisticActor(actor_net, in_keys=["logits"], spec=action_spec,
                                   distribution_class=OneHotCategorical, return_log_prob=True)
    # deactivate_vmap: the value net runs as two plain calls (state and next state) instead of under
    # torch.vmap; the values are the same, but the fused LIF kernel only runs outside vmap (and
    # TorchRL's LSTMModule cannot run under vmap at all). The core stays vmap-safe (tested).
    gae = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=critic, vectorized=True, deactivate_vmap=True)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coeff,
                       critic_coeff=cfg.critic_coeff, normalize_advantage=True, loss_critic_type="l2")
    loss.set_keys(value="state_value")
    gae.to(device)
    loss.to(device)
    optim = make_adam([{"params": list(actor.parameters()), "lr": cfg.actor_lr},
                       {"params": list(critic.parameters()), "lr": cfg.critic_lr}])
    return PPOLearner(actor, critic, TensorDictSequential(actor, critic), gae, loss, optim, cfg, minibatch,
                      check_finite=check_finite)
