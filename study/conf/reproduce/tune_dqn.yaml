# @package _global_
# The tuning protocol's DQN-family runs (study/tuning/protocol.yaml; python study/tune.py): the
# second edition's budget (50k frames, greedy curve every 5k), each trial's overrides on the command line.
defaults:
  - _dqn
