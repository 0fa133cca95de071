# @package _global_
# Paper table 2, PPO columns: PPO vs OSFD-PPO on Maze-U, Maze-S and Pac-Man mediumClassic (r=1).
defaults:
  - _budget
  - override /algo: ppo  # a PPO sweep: `+reproduce=NAME` alone trains PPO, not the default DQN
total_frames: 102400           # 200 batches of 8 envs x 64 steps
eval:
  interval: 10240
hydra:
  sweeper:
    params:
      algo: ppo
      env: u_shape,s_shape,mediumClassic
      model: ann,osfd
      seed: range(5)
