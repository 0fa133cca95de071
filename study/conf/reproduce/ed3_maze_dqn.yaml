# @package _global_
# Third edition (study/third_edition/plan.yaml): paper tables 1 and 3(a), maze rows, every method at its tuned config.
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,spiral,room
      +tuned: ann,drqn,snn,osfd
      seed: range(10)
