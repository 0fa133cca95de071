# @package _global_
# Paper table 3(b): OSFD-DQN without the adaptive leak (w/o REPC) at tau 0.1 / 0.5 / 0.9 on the table's three
# mazes (U, S, spiral; it has no room row). The adaptive column is maze_dqn's model=osfd.
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,spiral
      model: osfd_fixed
      model.tau: 0.1,0.5,0.9
      seed: range(5)
