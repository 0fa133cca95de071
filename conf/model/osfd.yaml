# OSFD: residual membrane carried across steps, leak adapted from consecutive features (eq. 15)
family: osfd
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
tau_min: 0.1
tau_max: 0.9
beta: 5.0
tau_per_channel: false
threshold: 1.0
surrogate: atan
detach_reset: false
