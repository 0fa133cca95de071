seed: 7
total_frames: 50000
device: cpu
threads: 1
check_finite: true
collector:
  frames_per_batch: 100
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
  episodes: 20
  interval: 5000
  curve_episodes: 5
  max_steps: null
  video: false
  epsilon_episodes: 20
  epsilon: 0.05
resume: null
algo:
  name: dqn
  double: false
  gamma: 0.95
  lr: 0.0002
  batch_size: 32
  buffer_size: 50000
  init_random_frames: 300
  train_every: 4
  target_update: soft
  hard_update_interval: 100
  soft_update_tau: 0.005
  eps_init: 1.0
  eps_end: 0.1
  eps_decay_frames: 25000
  max_grad_norm: 10.0
  reward_scale: 1.0
  loss: l2
  replay:
    mode: auto
    slice_len: 8
    burn_in: 2
    half_state: false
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
  init: firing
  init_rate: 0.1
  psi: synaptic
  tau_min: 0.1
  tau_max: 0.5
  beta: 20.0
  cos_center: 0.9
  tau_per_channel: false
env:
  kind: pacman
  layout: smallGrid
  label: pacman-smallGrid
  radius: 1
  noise: 0.0
  ghost_policy: random
  max_steps: 500
  backbone: grid
  num_envs: 4
  options: {}
