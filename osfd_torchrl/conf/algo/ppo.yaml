# @package _global_
# PPO (paper table 6: gamma 0.98, actor lr 1e-4, critic lr 1e-3, GAE 0.95, 10 epochs, clip 0.2).
# Global package: PPO's batch is [algo.num_envs, algo.rollout_len], so besides algo.* this file sets the
# collector's two batch keys (config.yaml lists _self_ first, so these win over its Q-learning defaults).
algo:
  name: ppo
  gamma: 0.98
  gae_lambda: 0.95
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  epochs: 10
  clip_epsilon: 0.2
  entropy_coeff: 0.01
  critic_coeff: 1.0
  num_envs: 8                # parallel episodes per batch (rows of the [num_envs, T] batch)
  rollout_len: 64            # steps per row; frames_per_batch = num_envs * rollout_len
  minibatch: auto            # transitions: single steps from their stored state (paper) | rows: whole rows, BPTT
                             # | auto: rows for drqn (LSTMModule cannot replay single steps), transitions otherwise
  minibatch_size: 64         # transitions per minibatch
  minibatch_rows: 2          # rows per minibatch (minibatch=rows; a stateful net needs contiguous sequences)
  max_grad_norm: 0.5
  continuous: false          # maze only: PointMaze's continuous force instead of compass moves
collector:
  num_envs: ${algo.num_envs}   # follows algo.num_envs: set that one (another value here is refused)
  frames_per_batch: null       # null: algo.num_envs * algo.rollout_len (a value must equal that product)
