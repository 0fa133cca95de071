# @package _global_
# Paper table 3(b), mediumClassic row: fixed tau 0.1 / 0.5 / 0.9 (adaptive: pacman_radius's model=osfd at r=1).
defaults:
  - /reproduce/first_edition/_dqn
hydra:
  sweeper:
    params:
      env: mediumClassic
      model: osfd_fixed
      model.tau: 0.1,0.5,0.9
      seed: range(5)
