# @package _global_
# The tuning protocol's PPO runs (study/tuning/protocol.yaml; python study/tune.py): table 2's
# budget (ppo.yaml: 102,400 frames, greedy curve every 10,240), each trial's overrides on the command line.
defaults:
  - ppo
