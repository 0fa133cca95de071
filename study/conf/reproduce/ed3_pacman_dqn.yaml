# @package _global_
# Third edition (study/third_edition/plan.yaml): paper tables 1 and 3(a), Pac-Man rows at r=1 (no noise).
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: mediumClassic,smallGrid
      +tuned: ann,drqn,snn,osfd
      seed: range(10)
