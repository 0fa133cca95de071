# @package _global_
# Paper table 3(a), Pac-Man capsuleClassic with observation noise 0.1 / 0.3 / 0.5 (radius 1).
defaults:
  - /reproduce/first_edition/_dqn
hydra:
  sweeper:
    params:
      env: capsuleClassic
      env.noise: 0.1,0.3,0.5
      model: drqn,ann,snn,osfd
      seed: range(5)
