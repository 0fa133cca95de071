"""Whole-loop efficiency of training: frames/s of ``osfd_torchrl.train``'s loop against the floor its
parts set, each part measured alone in the same run (one thread, best of rounds).

For the Double-DQN config (``algo=ddqn`` as shipped, the issue's own measurement; plus the env / model /
backbone chosen here; lines say ``dqn`` as the issue's format does) the floor per frame is

    env step alone + bare policy step + bare update / train_every

- env step alone: the raw engine (the gymnasium env's ``step`` for a wrapped env, the native env's
  ``_step`` and partial ``_reset`` for a batched one), random actions, the same number of boards, per board;
- bare policy step: the network called directly on a prebuilt TensorDict, one action per board
  (no Q-value module, exploration or collector), per board;
- bare update: the network's own Double-DQN update at the minibatch size, called directly: online
  forward + backward, the two no-grad passes on the next states, MSE, fused Adam; no replay
  sampling, loss module or target updater.

For PPO (``algo=ppo`` as shipped: a ``[num_envs, rollout_len]`` batch, ``epochs`` passes of GAE and
minibatch updates) the floor per frame is

    env step alone + bare policy step + epochs * (GAE passes + minibatches * bare update) / batch frames

- bare policy step: actor and critic called directly, one action per board;
- GAE passes: the critic called directly on the batch's states and next states (no grad);
- bare update: actor and critic forward + backward at the minibatch size (single transitions from
  their stored state, the paper's protocol) with the clipped objective, value MSE and entropy written
  out in plain torch, fused Adam; no GAE module, loss module or gradient clipping.

Loop efficiency = the loop's measured frames/s / the floor's frames/s (goal of issue 13: >= 0.7). Ends
with machine-readable lines such as ``loop efficiency dqn osfd mlp maze: 0.74``,
``loop efficiency ppo osfd grid maze: 0.71``, ``ratio default/one-env dqn osfd maze frames/s: 2.10`` and,
where both models ran, ``loop ratio osfd/ann dqn grid maze: 0.85 (efficiency 0.62 vs 0.75)`` (frames/s of
OSFD's loop over the ANN's of the same config, measured in one run; issue 39's goal: >= 1.0).

Usage: python benchmarks/bench_loop.py [--frames 3000] [--envs maze pacman] [--models ann osfd]
       [--backbones mlp grid] [--algos dqn ppo] [--num-envs N]  (default: the config's collector.num_envs)
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
import torch
import torch.nn.functional as F
from bench_training import loop_rate  # the training loop's frames/s (benchmarks/ is on the path as a script)
from tensordict import TensorDict

from osfd_torchrl.algorithms.optim import make_adam
from osfd_torchrl.modules import LIFCore
from osfd_torchrl.training.builders import build_env, build_model
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.learner import make_learner

ENVS = {"maze": "u_shape", "pacman": "mediumClassic"}


def cfg_of(*overrides):
    return compose_config("logger.progress=false", *overrides)


def best_us(fn, budget: float = 0.3, rounds: int = 5) -> float:
    """Best per-call time (µs) over ``rounds`` of enough calls for ~budget/rounds seconds each."""
    fn()
    fn()
    t0, n = time.perf_counter(), 0
    while time.perf_counter() - t0 < budget / rounds:
        fn()
        n += 1
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(max(3, n)):
            fn()
        best = min(best, (time.perf_counter() - t0) / max(3, n))
    return best * 1e6


def env_alone_us(env) -> float:
    """The raw engine's step per board (µs), random actions, finished boards reset as the env does."""
    base = env.base_env
    n = max(1, env.batch_size.numel())
    gym_env = getattr(base, "_env", None)
    if gym_env is not None and n == 1:  # a wrapped gymnasium env: its own step
        gym_env.reset(seed=0)
        space = gym_env.action_space
        space.seed(0)

        def step():
            _, _, term, trunc, _ = gym_env.step(space.sample())
            if term or trunc:
                gym_env.reset()
        return best_us(step)
    base.reset()
    spec = base.full_action_spec[base.action_key]
    done_key = "done"

    def step():
        td = TensorDict({base.action_key: spec.rand()}, base.batch_size)
        out = base._step(td)
        done = out.get(done_key)
        if done.any():
            base._reset(TensorDict({"_reset": done}, base.batch_size))
    return best_us(step) / n


def _prebuilt(net, batch: int, obs_shape) -> TensorDict:
    td = TensorDict({"observation": torch.rand(batch, *obs_shape),
                     "is_init": torch.zeros(batch, 1, dtype=torch.bool)}, [batch])
    if isinstance(net, LIFCore):
        for k in net.state_keys:
            td[k] = torch.rand(batch, *net._state_shapes[k])
    return td


def policy_alone_us(net, boards: int, obs_shape) -> float:
    """The network called directly for one action per board (µs per board)."""
    td = _prebuilt(net, boards, obs_shape)

    def act():
        with torch.no_grad():
            net(td)
    return best_us(act) / boards


def direct_call(net, batch: int):
    """``f(module, x) -> output``: ``net``'s arithmetic called directly at ``batch`` (a LIFCore's
    decision from prebuilt states, no TensorDict; an ANN's ``nn.Sequential``)."""
    if isinstance(net, LIFCore):
        n = len(net.synapses)
        states = [torch.rand(batch, *s) for s in net.layer_shapes]
        psi = states if net.params.adaptive else [None] * n

        def call(module, x):
            return module._decide(x, states, psi, None)[0]
    else:
        def call(module, x):
            return module.net(x)
    return call


def update_alone_us(net, batch: int, obs_shape, n_actions: int, gamma: float, lr: float) -> float:
    """The network's own Double-DQN update at ``batch``, called directly (µs)."""
    target = copy.deepcopy(net)
    for p in target.parameters():
        p.requires_grad_(False)
    optim = make_adam(net.parameters(), lr=lr)
    obs, nobs = torch.rand(batch, *obs_shape), torch.rand(batch, *obs_shape)
    a = torch.randint(n_actions, (batch, 1))
    r, term = torch.rand(batch, 1), torch.zeros(batch, 1)
    q = direct_call(net, batch)

    def update():
        pred = q(net, obs).gather(-1, a)
        with torch.no_grad():
            best = q(net, nobs).argmax(-1, keepdim=True)
            y = r + gamma * (1 - term) * q(target, nobs).gather(-1, best)
        loss = F.mse_loss(pred, y)
        optim.zero_grad()
        loss.backward()
        optim.step()
    return best_us(update)


def measure(cfg, frames: int) -> dict[str, float]:
    boards = int(cfg.collector.num_envs)
    env = build_env(cfg.env, 0, boards)
    learner = make_learner(cfg, build_env(cfg.env, 0, 1))
    net = learner.qnet[0]
    obs_shape = tuple(env.observation_spec["observation"].shape[env.batch_dims:])
    n_actions = env.action_spec_unbatched.shape[-1]
    parts = {"env": env_alone_us(env), "policy": policy_alone_us(net, boards, obs_shape),
             "update": update_alone_us(copy.deepcopy(net), int(cfg.algo.batch_size), obs_shape, n_actions,
                                       float(cfg.algo.gamma), float(cfg.algo.lr))}
    env.close()
    floor_us = parts["env"] + parts["policy"] + parts["update"] / float(cfg.algo.train_every)
    fps = loop_rate(cfg, frames, warmup=max(int(cfg.algo.init_random_frames) + 200, 500))
    return {**parts, "floor_fps": 1e6 / floor_us, "fps": fps, "efficiency": fps * floor_us / 1e6}


def ppo_parts_us(cfg, boards: int, obs_shape, n_actions: int) -> dict[str, float]:
    """PPO's parts alone: policy step per board, GAE passes and one bare minibatch update (µs)."""
    actor = build_model(cfg.model, obs_shape, n_actions, out_key="logits", state_prefix="actor")
    critic = build_model(cfg.model, obs_shape, 1, out_key="state_value", state_prefix="critic")
    a = cfg.algo
    frames = int(a.num_envs) * int(a.rollout_len)
    mb = int(a.minibatch_size)
    act_a, act_c = direct_call(actor, boards), direct_call(critic, boards)
    x_act = torch.rand(boards, *obs_shape)

    def policy():
        with torch.no_grad():
            logits = act_a(actor, x_act)
            torch.multinomial(logits.softmax(-1), 1)
            act_c(critic, x_act)
    gae_c = direct_call(critic, frames)
    obs_all, nobs_all = torch.rand(frames, *obs_shape), torch.rand(frames, *obs_shape)

    def gae():
        with torch.no_grad():
            gae_c(critic, obs_all)
            gae_c(critic, nobs_all)
    upd_a, upd_c = direct_call(actor, mb), direct_call(critic, mb)
    optim = make_adam([{"params": list(actor.parameters()), "lr": float(a.actor_lr)},
                       {"params": list(critic.parameters()), "lr": float(a.critic_lr)}])
    obs = torch.rand(mb, *obs_shape)
    act = torch.randint(n_actions, (mb, 1))
    old_logp, adv, ret = torch.randn(mb), torch.randn(mb), torch.randn(mb, 1)
    eps, c_ent = float(a.clip_epsilon), float(a.entropy_coeff)

    def update():
        logp_all = upd_a(actor, obs).log_softmax(-1)
        logp = logp_all.gather(-1, act).squeeze(-1)
        ratio = (logp - old_logp).exp()
        objective = -torch.min(ratio * adv, ratio.clamp(1 - eps, 1 + eps) * adv).mean()
        entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
        value = F.mse_loss(upd_c(critic, obs), ret)
        loss = objective + value - c_ent * entropy
        optim.zero_grad()
        loss.backward()
        optim.step()
    minibatches = -(-frames // mb)
    return {"policy": best_us(policy) / boards, "gae": best_us(gae), "update": best_us(update),
            "per_frame_update": int(a.epochs) * (best_us(gae) + minibatches * best_us(update)) / frames}


def measure_ppo(cfg, frames: int) -> dict[str, float]:
    boards = int(cfg.algo.num_envs)
    env = build_env(cfg.env, 0, boards)
    obs_shape = tuple(env.observation_spec["observation"].shape[env.batch_dims:])
    n_actions = env.action_spec_unbatched.shape[-1]
    parts = {"env": env_alone_us(env), **ppo_parts_us(cfg, boards, obs_shape, n_actions)}
    env.close()
    floor_us = parts["env"] + parts["policy"] + parts["per_frame_update"]
    batch = int(cfg.algo.num_envs) * int(cfg.algo.rollout_len)
    fps = loop_rate(cfg, max(frames, 2 * batch), warmup=batch)
    return {**parts, "floor_fps": 1e6 / floor_us, "fps": fps, "efficiency": fps * floor_us / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--models", nargs="+", default=["ann", "osfd"])
    ap.add_argument("--backbones", nargs="+", default=["mlp", "grid"])
    ap.add_argument("--algos", nargs="+", default=["dqn", "ppo"], choices=["dqn", "ppo"])
    ap.add_argument("--num-envs", type=int, default=None, help="collector.num_envs (default: the config's)")
    ap.add_argument("--compare-one-env", action="store_true", help="also the loop with collector.num_envs=1")
    args = ap.parse_args()
    torch.set_num_threads(1)
    lines = []
    results: dict[tuple[str, str, str, str], dict[str, float]] = {}  # (algo, model, backbone, env) -> r
    if "dqn" in args.algos:
        print("Double-DQN loop, one thread; parts in µs per frame (update: µs per update)")
        print(f"{'config':<28}{'boards':>7}{'env':>8}{'policy':>8}{'update':>9}{'floor/s':>9}{'loop/s':>9}"
              f"{'eff':>6}")
    for env in args.envs if "dqn" in args.algos else []:
        for model in args.models:
            for backbone in args.backbones:
                over = [f"env={ENVS[env]}", "algo=ddqn", f"model={model}", f"model.backbone={backbone}"]
                if args.num_envs is not None:
                    over.append(f"collector.num_envs={args.num_envs}")
                cfg = cfg_of(*over)
                r = results["dqn", model, backbone, env] = measure(cfg, args.frames)
                name = f"dqn {model} {backbone} {env}"
                print(f"{name:<28}{int(cfg.collector.num_envs):>7}{r['env']:>8.0f}{r['policy']:>8.0f}"
                      f"{r['update']:>9.0f}{r['floor_fps']:>9.0f}{r['fps']:>9.0f}{r['efficiency']:>6.2f}")
                lines.append(f"loop efficiency {name}: {r['efficiency']:.2f}")
                if args.compare_one_env and backbone == args.backbones[0]:
                    one = loop_rate(cfg_of(*over, "collector.num_envs=1"), args.frames, 500)
                    lines.append(f"ratio default/one-env dqn {model} {env} frames/s: {r['fps'] / one:.2f} "
                                 f"({r['fps']:.0f} vs {one:.0f})")
    if "ppo" in args.algos:
        print("PPO loop, one thread; parts in µs per frame (gae: µs per pass over the batch, update: µs per "
              "minibatch update)")
        print(f"{'config':<28}{'boards':>7}{'env':>8}{'policy':>8}{'gae':>8}{'update':>9}{'floor/s':>9}"
              f"{'loop/s':>9}{'eff':>6}")
    for env in args.envs if "ppo" in args.algos else []:
        for model in args.models:
            for backbone in args.backbones:
                cfg = cfg_of(f"env={ENVS[env]}", "algo=ppo", f"model={model}", f"model.backbone={backbone}")
                r = results["ppo", model, backbone, env] = measure_ppo(cfg, args.frames)
                name = f"ppo {model} {backbone} {env}"
                print(f"{name:<28}{int(cfg.algo.num_envs):>7}{r['env']:>8.0f}{r['policy']:>8.0f}{r['gae']:>8.0f}"
                      f"{r['update']:>9.0f}{r['floor_fps']:>9.0f}{r['fps']:>9.0f}{r['efficiency']:>6.2f}")
                lines.append(f"loop efficiency {name}: {r['efficiency']:.2f}")
    for (algo, model, backbone, env), r in results.items():  # OSFD's loop against the ANN's of the same config
        ann = results.get((algo, "ann", backbone, env))
        if model == "osfd" and ann is not None:
            lines.append(f"loop ratio osfd/ann {algo} {backbone} {env}: {r['fps'] / ann['fps']:.2f} "
                         f"(efficiency {r['efficiency']:.2f} vs {ann['efficiency']:.2f})")
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    np.random.seed(0)
    main()
