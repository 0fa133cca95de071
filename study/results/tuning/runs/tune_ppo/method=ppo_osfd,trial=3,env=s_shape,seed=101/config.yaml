seed: 101
total_frames: 102400
device: cpu
threads: 1
check_finite: true
collector:
  frames_per_batch: null
  num_envs: 8
  workers: 1
logger:
  backend: csv
  log_interval: 2000
  progress: false
checkpoint:
  interval: 10000
  replay_buffer: false
eval:
  episodes: 20
  interval: 10240
  curve_episodes: 5
  max_steps: null
  video: false
  epsilon_episodes: 0
  epsilon: 0.05
resume: null
algo:
  name: ppo
  gamma: 0.98
  gae_lambda: 0.95
  actor_lr: 0.0003
  critic_lr: 0.001
  epochs: 10
  clip_epsilon: 0.2
  entropy_coeff: 0.001
  critic_coeff: 1.0
  num_envs: 8
  rollout_len: 64
  minibatch: auto
  minibatch_size: 64
  minibatch_rows: 2
  max_grad_norm: 0.5
  continuous: false
model:
  family: osfd
  backbone: grid
  hidden_sizes:
  - 512
  - 512
  threshold: 1.0
  surrogate: atan
  detach_reset: false
  backend: auto
  synapse_backend: auto
  init: default
  init_rate: 0.1
  psi: synaptic
  tau_min: 0.1
  tau_max: 0.9
  beta: 5.0
  cos_center: 0.5
  tau_per_channel: false
env:
  kind: maze
  task: s_shape
  label: maze-s_shape
  radius: 1
  frame_skip: 25
  n_actions: 4
  max_steps: null
  visited: false
  backbone: grid
  num_envs: 16
  options: {}
