# @package _global_
# CPU-sized budgets shared by every sweep of the reproduction study (make reproduce).
# The paper trains for hours per run; here the whole study (~330 runs) must fit 2 hours on 2 cores.
total_frames: 5000
checkpoint:
  interval: 0                  # only the final checkpoint
logger:
  progress: false
  log_interval: 500
