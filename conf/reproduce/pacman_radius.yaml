# @package _global_
# Tables 1-3(a) at radius 2 on mediumClassic (snn included: the paper's r=2 orderings), and the radius
# question at 3 and 4 (radius 1: pacman_dqn).
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: mediumClassic
      env.radius: 2,3,4
      model: drqn,ann,snn,osfd
      seed: range(5)
