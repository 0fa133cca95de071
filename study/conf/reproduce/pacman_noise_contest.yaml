# @package _global_
# Fig. 8(b): the four DQN methods on contestClassic at observation noise 0.1 / 0.3 / 0.5 / 0.7 (radius 1).
# In no table: the last sweep of the study.
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: contestClassic
      env.noise: 0.1,0.3,0.5,0.7
      model: drqn,ann,snn,osfd
      seed: range(5)
