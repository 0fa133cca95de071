# @package _global_
# Not part of the study: two tiny maze runs that check the study's machinery end to end
# (python study/reproduce.py --only smoke --runs /tmp/smoke/runs --work /tmp/smoke/work --out /tmp/smoke/out).
defaults:
  - _dqn
total_frames: 320
checkpoint:
  interval: 160
algo:
  eps_decay_frames: 160
  init_random_frames: 64
eval:
  interval: 160
  curve_episodes: 1
  episodes: 2
  max_steps: 50
hydra:
  sweeper:
    params:
      env: u_shape
      model: ann
      seed: range(2)
