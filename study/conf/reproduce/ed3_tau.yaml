# @package _global_
# Third edition (study/third_edition/plan.yaml): paper table 3(b): OSFD's tuned config at a constant tau (its adaptive column is ed3_maze_dqn's and ed3_pacman_dqn's OSFD).
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: u_shape,s_shape,spiral,mediumClassic
      +tuned: osfd
      +fixed_leak: tau0.1,tau0.5,tau0.9
      seed: range(10)
