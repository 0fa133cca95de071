# @package _global_
# Paper tables 1 and 3(a), Pac-Man rows without noise: smallGrid and mediumClassic at radius 1.
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: smallGrid,mediumClassic
      model: drqn,ann,snn,osfd
      seed: range(5)
