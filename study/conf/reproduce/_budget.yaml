# @package _global_
# The second edition's budget, shared by every sweep (python study/reproduce.py; make reproduce).
# 10x the first edition's frames; the paper's network (model.backbone auto: the grid net on maze and
# Pac-Man, the image net on MiniWorld) and each env's own collection (maze: 16 boards, Pac-Man: 4).
total_frames: 50000
checkpoint:
  interval: 10000              # a run killed mid-way resumes from its last checkpoint (reproduce.py does it)
logger:
  progress: false
  log_interval: 2000
eval:
  interval: 5000               # the learning curve of the greedy policy (eval_curve.csv): AUC, frames to threshold
  curve_episodes: 5
