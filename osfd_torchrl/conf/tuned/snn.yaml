# @package _global_
# snn: trial 4 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /model: snn
algo:
  batch_size: 128
  lr: 0.0002
  target_update: hard
model:
  init: firing
