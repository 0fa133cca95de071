# @package _global_
# Third edition (study/third_edition/plan.yaml): paper table 2, maze and Pac-Man rows, both PPO methods at their tuned configs.
defaults:
  - _ed3_ppo
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,mediumClassic
      +tuned: ppo_ann,ppo_osfd
      seed: range(10)
