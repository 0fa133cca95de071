# @package _global_
# The shared budget plus DQN's exploration schedule scaled to it.
defaults:
  - /reproduce/first_edition/_budget
collector:
  num_envs: 1                  # the first edition ran one env per run (before batched collection was the default)
model:
  backbone: mlp                # ... and the MLP backbone (before the paper's grid net was the default)
algo:
  eps_decay_frames: 2500       # epsilon 1 -> 0.1 over half the budget (paper: 7,500 frames of a far longer run)
