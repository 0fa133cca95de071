# @package _global_
# The third edition's PPO budget (study/third_edition/plan.yaml): the second edition's (200 batches of
# 8 envs x 64 steps, a curve point every 20 batches) with both final evaluations.
defaults:
  - _budget
  - override /algo: ppo
total_frames: 102400
eval:
  interval: 10240
  episodes: 20
  epsilon_episodes: 20
  epsilon: 0.05
