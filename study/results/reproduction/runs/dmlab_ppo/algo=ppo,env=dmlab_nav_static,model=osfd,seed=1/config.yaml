seed: 1
total_frames: 20480
device: cpu
threads: 1
check_finite: true
collector:
  frames_per_batch: null
  num_envs: 4
  workers: 1
logger:
  backend: csv
  log_interval: 2000
  progress: false
checkpoint:
  interval: 10000
  replay_buffer: false
eval:
  episodes: 10
  interval: 4096
  curve_episodes: 5
  max_steps: null
  video: false
resume: null
algo:
  name: ppo
  gamma: 0.98
  gae_lambda: 0.95
  actor_lr: 0.0001
  critic_lr: 0.001
  epochs: 10
  clip_epsilon: 0.2
  entropy_coeff: 0.01
  critic_coeff: 1.0
  num_envs: 4
  rollout_len: 128
  minibatch: auto
  minibatch_size: 64
  minibatch_rows: 2
  max_grad_norm: 0.5
  continuous: false
model:
  family: osfd
  backbone: image
  hidden_sizes:
  - 512
  - 512
  threshold: 1.0
  surrogate: atan
  detach_reset: false
  backend: auto
  synapse_backend: auto
  tau_min: 0.1
  tau_max: 0.9
  beta: 5.0
  tau_per_channel: false
env:
  kind: dmlab
  level: nav_maze_static
  label: dmlab-nav_maze_static
  obs_size: 64
  frame_stack: 1
  max_steps: null
  backbone: image
  options: {}
