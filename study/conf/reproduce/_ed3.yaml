# @package _global_
# The third edition's budget (study/third_edition/plan.yaml), shared by its DQN-family sweeps: the second
# edition's frames and curve, and both final evaluations: 20 greedy episodes (the primary measure) and the
# same 20 boards acting epsilon-greedily with epsilon 0.05 (DQN's own evaluation protocol).
defaults:
  - _dqn
eval:
  episodes: 20
  epsilon_episodes: 20
  epsilon: 0.05
