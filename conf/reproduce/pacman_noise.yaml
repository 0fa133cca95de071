# @package _global_
# Table 3(a) capsuleClassic at observation noise 0.1 / 0.3 / 0.5, and fig. 8's question (OSFD degrades
# least) with 0.7 and a second layout, contestClassic (radius 1).
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: capsuleClassic,contestClassic
      env.noise: 0.1,0.3,0.5,0.7
      model: drqn,ann,snn,osfd
      seed: range(5)
