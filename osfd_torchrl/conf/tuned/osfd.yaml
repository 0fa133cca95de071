# @package _global_
# osfd: trial 2 of study/tuning/protocol.yaml, the tuning's winner
# (study/results/tuning/results.md). Written by study/tune.py; do not edit by hand.
defaults:
  - override /model: osfd
algo:
  batch_size: 32
  lr: 0.0002
  target_update: soft
model:
  beta: 20.0
  cos_center: 0.9
  init: firing
  psi: synaptic
  tau_max: 0.5
