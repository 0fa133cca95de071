# OSFD without the adaptive leak (paper: OSFD w/o REPC), tau 0.1 / 0.5 / 0.9
family: osfd_fixed
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
tau: 0.5
threshold: 1.0
surrogate: atan
detach_reset: false
