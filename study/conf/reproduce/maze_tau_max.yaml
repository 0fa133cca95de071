# @package _global_
# Sensitivity, not a table of the paper: OSFD-DQN with the adaptive leak's range capped at tau_max 0.5 (tau in
# [0.1, 0.5] instead of the default [0.1, 0.9]; the paper gives no range) on maze_dqn's four mazes. In
# maze_dqn the default OSFD's tau sits at 0.80-0.89 and its greedy policy trails its own training
# episodes; one diagnostic run at tau_max 0.5 did not. The report labels these runs
# "dqn-osfd (tau_max=0.5)" and keeps them out of every paper table and claim (comparison.md's last section).
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,spiral,room
      model: osfd
      model.tau_max: 0.5
      seed: range(5)
