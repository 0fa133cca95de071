# @package _global_
# The first edition (5,000 frames, MLP, one env): kept to re-run its side table, e.g.
#   python -m osfd_torchrl.train -m +reproduce=first_edition/maze_dqn
# CPU-sized budgets shared by every sweep of the first reproduction study.
# The paper trains for hours per run; here the whole study (~330 runs) must fit 2 hours on 2 cores.
total_frames: 5000
checkpoint:
  interval: 0                  # only the final checkpoint
logger:
  progress: false
  log_interval: 500
