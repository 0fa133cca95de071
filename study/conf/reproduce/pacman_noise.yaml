# @package _global_
# Table 3(a) capsuleClassic at observation noise 0.1 / 0.3 / 0.5, and 0.7 for fig. 8(a)'s question (OSFD
# degrades least), radius 1. Fig. 8(b), contestClassic, is pacman_noise_contest (run last).
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: capsuleClassic
      env.noise: 0.1,0.3,0.5,0.7
      model: drqn,ann,snn,osfd
      seed: range(5)
