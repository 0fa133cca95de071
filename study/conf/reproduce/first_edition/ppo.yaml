# @package _global_
# Paper table 2, PPO columns: PPO vs OSFD-PPO on Maze-U, Maze-S and Pac-Man mediumClassic (r=1).
defaults:
  - /reproduce/first_edition/_budget
total_frames: 8192             # 16 batches of 8 envs x 64 steps
model:
  backbone: mlp                # the first edition's network (before the paper's grid net was the default)
hydra:
  sweeper:
    params:
      algo: ppo
      env: u_shape,s_shape,mediumClassic
      model: ann,osfd
      seed: range(5)
