# @package _global_
# ppo_osfd: trial 1 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /algo: ppo
  - override /model: osfd
algo:
  actor_lr: 0.0003
  entropy_coeff: 0.01
model:
  init: firing
