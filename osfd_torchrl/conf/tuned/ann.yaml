# @package _global_
# ann: trial 2 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /model: ann
algo:
  batch_size: 32
  lr: 0.0002
  target_update: soft
