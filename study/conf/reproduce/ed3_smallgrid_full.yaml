# @package _global_
# Third edition (study/third_edition/plan.yaml): a control, not a claim: smallGrid with the full board in view, so that one Pac-Man grid is learnable by some method (at r=1 no method learned it in the second edition).
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: smallGrid
      env.radius: "null"  # the full board
      +tuned: ann,drqn,snn,osfd
      seed: range(10)
