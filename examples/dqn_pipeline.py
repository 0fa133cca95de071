"""OSFD-DQN from the project's public API and plain TorchRL pieces, with no training loop of the project's own.

An OSFD Q-network (``make_model("osfd", ...)``, a ``LIFCore``) on the U-shaped maze: the env carries the
membranes through the core's primer, a TorchRL ``Collector`` collects, a replay buffer stores every
transition with its state, and ``DQNLoss`` (double DQN) trains on single transitions replayed from their
stored state. Run it with ``python examples/dqn_pipeline.py`` (a few seconds on one CPU core).
"""

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule
from torchrl.objectives import DQNLoss, HardUpdate

from osfd_torchrl import make_model
from osfd_torchrl.algorithms import FirstMaxQValueModule
from osfd_torchrl.envs import make_env


def main(frames: int = 1000, seed: int = 0) -> dict:
    torch.manual_seed(seed)
    env = make_env("maze:u_shape", radius=1, seed=seed)  # TorchRL env with InitTracker, StepCounter, RewardSum
    spec = env.action_spec  # one-hot over the 4 compass moves
    net = make_model("osfd", env.observation_spec["observation"].shape, spec.shape[-1], hidden_sizes=(128, 128))
    env.append_transform(net.make_tensordict_primer())  # lif_v, lif_psi (all membranes, features): zeros at reset
    # TorchRL's QValueModule, except at a tie of action values (binary spikes do tie): one action, the first
    qnet = TensorDictSequential(net, FirstMaxQValueModule(spec=spec))  # writes action_value and the greedy action
    explore = EGreedyModule(spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=frames)
    collector = Collector(env, TensorDictSequential(qnet, explore), frames_per_batch=100, total_frames=frames)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(frames), batch_size=32)
    loss = DQNLoss(qnet, action_space=spec, delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=0.95)
    target_update = HardUpdate(loss, value_network_update_interval=100)
    optim = torch.optim.Adam(loss.parameters(), lr=2e-4)

    weights_before = torch.nn.utils.parameters_to_vector(net.parameters()).detach().clone()
    collected, updates, losses = 0, 0, []
    for data in collector:  # [100] steps; each holds lif_* (state read) and ("next", lif_*) (state written)
        collected += data.numel()
        buffer.extend(data)
        explore.step(data.numel())
        for _ in range(data.numel() // 4):  # one update per 4 frames
            sample = buffer.sample().unsqueeze(-1)  # [32, 1]: 32 single transitions, each from its stored state
            value = loss(sample)["loss"]  # online net from lif_*, target net from ("next", lif_*)
            optim.zero_grad()
            value.backward()
            optim.step()
            target_update.step()
            updates += 1
            losses.append(value.item())
        collector.update_policy_weights_()
    collector.shutdown()
    change = (torch.nn.utils.parameters_to_vector(net.parameters()) - weights_before).abs().max().item()
    return {"frames": collected, "updates": updates, "last_loss": losses[-1], "weight_change": change,
            "state_keys": net.state_keys, "last_batch": data}


if __name__ == "__main__":
    result = main()
    print(f"{result['frames']} frames, {result['updates']} updates, last loss {result['last_loss']:.4f}, "
          f"largest weight change {result['weight_change']:.2e}")
