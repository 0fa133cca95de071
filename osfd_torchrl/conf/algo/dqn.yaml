# DQN (paper table 6: gamma 0.95, lr 2e-4, batch 32, buffer 50k, target copy every 100 updates,
# epsilon 1 -> 0.1 over 7500 frames, 300 random frames before learning)
name: dqn
double: false
gamma: 0.95
lr: 2.0e-4
batch_size: 32
buffer_size: 50000
init_random_frames: 300
train_every: 4               # frames per gradient update (update-to-data ratio 1/4)
target_update: hard          # hard (copy every hard_update_interval updates) | soft
hard_update_interval: 100
soft_update_tau: 0.005
eps_init: 1.0
eps_end: 0.1
eps_decay_frames: 7500
max_grad_norm: 10.0
reward_scale: 1.0            # the loss learns from reward x this (the envs, returns and evaluations keep the game's score)
loss: l2
replay:
  mode: auto                 # single (transitions with their stored state) | slices | auto (slices for drqn)
  slice_len: 8
  burn_in: 2                 # slices: first steps only warm the state up, no loss
  half_state: false          # store recurrent state in float16 in the replay buffer
