# @package _global_
# Paper tables 1, 2 and 3(a), Pac-Man mediumClassic at observation radius 1 and 2.
defaults:
  - /reproduce/first_edition/_dqn
hydra:
  sweeper:
    params:
      env: mediumClassic
      env.radius: 1,2
      model: drqn,ann,snn,osfd
      seed: range(5)
