# @package _global_
# Third edition (study/third_edition/plan.yaml): paper table 3(a)'s noise rows and fig. 8's noise claim: capsuleClassic at r=1, noise 0.1 and 0.5.
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: capsuleClassic
      env.noise: 0.1,0.5
      +tuned: ann,drqn,snn,osfd
      seed: range(10)
