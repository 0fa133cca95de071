# ReLU network: the DQN / DDQN / PPO / SARSA baseline
family: ann
backbone: auto                # auto: the env's choice (grid on maze/Pac-Man, image on dmlab, else mlp) | mlp | grid | image
hidden_sizes: [512, 512]
