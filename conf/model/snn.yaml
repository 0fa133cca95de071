# Vanilla directly-trained SNN (DSQN / SNN-PPO): T steps per decision, state reset every decision
family: snn
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
time_steps: 4
tau: 0.5
threshold: 1.0
surrogate: atan
detach_reset: false
