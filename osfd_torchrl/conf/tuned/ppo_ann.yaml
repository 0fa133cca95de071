# @package _global_
# ppo_ann: trial 3 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /algo: ppo
  - override /model: ann
algo:
  actor_lr: 0.0003
  entropy_coeff: 0.001
