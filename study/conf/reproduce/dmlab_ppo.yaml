# @package _global_
# Paper table 2, DeepMind Lab rows, on two MiniWorld stand-ins: PPO vs OSFD-PPO with the image net.
# Software-rendered 3D costs ~30 ms a trained frame here, so two levels at 20,480 frames (40 batches of
# 4 envs x 128 steps; episodes at the levels' own budgets).
defaults:
  - _budget
  - override /algo: ppo  # a PPO sweep: `+reproduce=NAME` alone trains PPO, not the default DQN
total_frames: 20480
algo:
  num_envs: 4
  rollout_len: 128
eval:
  interval: 4096
  episodes: 10
hydra:
  sweeper:
    params:
      algo: ppo
      env: dmlab_nav_static,dmlab_seekavoid
      model: ann,osfd
      seed: range(5)
