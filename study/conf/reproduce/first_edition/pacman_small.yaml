# @package _global_
# Paper table 3(a), Pac-Man smallGrid (radius 1).
defaults:
  - /reproduce/first_edition/_dqn
hydra:
  sweeper:
    params:
      env: smallGrid
      model: drqn,ann,snn,osfd
      seed: range(5)
