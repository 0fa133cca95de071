"""A short tour of the spiking core on CartPole (``python -m osfd_torchrl.demo``).

It builds an OSFD Q-network, lets a TorchRL ``Collector`` carry the membranes (primer registered
automatically), replays single transitions and slices through ``DQNLoss(double_dqn=True)``, and
prints what the neurons did.
"""

from __future__ import annotations

import time

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import GymEnv, StepCounter, TransformedEnv
from torchrl.modules import EGreedyModule
from torchrl.objectives import DQNLoss, HardUpdate

from .algorithms.exploration import FirstMaxQValueModule
from .models import make_model


def main(frames: int = 3000, seed: int = 0) -> None:
    torch.manual_seed(seed)
    env = TransformedEnv(GymEnv("CartPole-v1"), StepCounter())
    env.set_seed(seed)
    spec = env.action_spec
    qnet = make_model("osfd", env.observation_spec["observation"].shape, spec.shape[-1], hidden_sizes=(128, 128))
    # QValueModule, except at a tie of action values (binary spikes do tie): one action, the first maximal
    qnet_head = TensorDictSequential(qnet, FirstMaxQValueModule(spec=spec))
    explore = EGreedyModule(spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=frames // 2)
    policy = TensorDictSequential(qnet_head, explore)
    collector = Collector(env, policy, frames_per_batch=100, total_frames=frames,
                          auto_register_policy_transforms=True)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(frames), batch_size=64)
    loss = DQNLoss(qnet_head, action_space=spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=0.95)
    updater = HardUpdate(loss, value_network_update_interval=100)
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    print(qnet)
    start, returns = time.time(), []
    for data in collector:
        rb.extend(data)
        ends = data["next", "done"].squeeze(-1)
        returns += data["next", "step_count"][ends].flatten().tolist()
        for _ in range(25):
            # single transitions: [N, 1] = N length-1 sequences, each from its stored membrane
            sample = rb.sample().unsqueeze(-1)
            out = loss(sample)
            optim.zero_grad()
            out["loss"].backward()
            optim.step()
            updater.step()
        explore.step(data.numel())
        collector.update_policy_weights_()
    collector.shutdown()
    last = data
    rates = [(v != 0).float().mean().item() for v in qnet.layer_views(last["next", qnet.membrane_key], "v")]
    print(f"\n{frames} frames in {time.time() - start:.1f}s; episodes: {len(returns)}")
    if returns:
        k = max(1, len(returns) // 5)
        print(f"episode length: first {k} mean {sum(returns[:k]) / k:.1f}, last {k} mean {sum(returns[-k:]) / k:.1f}")
    print(f"last DQN loss {out['loss'].item():.4f}")
    print("non-zero residual membrane share per layer:", [round(r, 3) for r in rates])
    print("note: this is a demo of the core; the training entry point is `python -m osfd_torchrl.train`"
          " once it exists.")


if __name__ == "__main__":
    main()
