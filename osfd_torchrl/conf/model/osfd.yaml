# OSFD: residual membrane carried across steps, leak adapted from consecutive features (eq. 15):
#   tau = tau_min + (tau_max - tau_min) * sigmoid(beta * (cos(psi_t, psi_{t-1}) - cos_center))
defaults:
  - _lif
  - _self_
family: osfd
psi: synaptic                 # what psi_SNN is: synaptic (current without bias) | input (the layer's input spikes) | current_bias (the editions 1-2 reading)
tau_min: 0.1
tau_max: 0.9
beta: 5.0
cos_center: 0.5               # c0: the cosine at which tau sits mid-range (eq. 15 as printed: 0; editions 1-2: 0)
tau_per_channel: false
