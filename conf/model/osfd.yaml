# OSFD: residual membrane carried across steps, leak adapted from consecutive features (eq. 15)
defaults:
  - _lif
  - _self_
family: osfd
tau_min: 0.1
tau_max: 0.9
beta: 5.0
tau_per_channel: false
