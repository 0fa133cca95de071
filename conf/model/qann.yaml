# Spiking, one step per decision, membrane zeroed every step (activation-quantized ANN, paper fig. 1c)
family: qann
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
threshold: 1.0
surrogate: atan
detach_reset: false
