# @package _global_
# drqn: trial 4 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /model: drqn
algo:
  batch_size: 128
  lr: 0.0002
  replay:
    burn_in: 4
    slice_len: 16
  target_update: hard
