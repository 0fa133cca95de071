# @package _global_
# The shared budget plus DQN's exploration schedule scaled to it, as in the first edition.
defaults:
  - _budget
algo:
  eps_decay_frames: 25000      # epsilon 1 -> 0.1 over half the budget (paper: 7,500 frames of a far longer run)
