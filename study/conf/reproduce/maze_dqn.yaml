# @package _global_
# Paper tables 1 and 3(a), maze rows: DQN, DRQN, DSQN-style snn (T=4), OSFD-DQN at radius 1.
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,spiral,room
      model: drqn,ann,snn,osfd
      seed: range(5)
