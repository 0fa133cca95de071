# ReLU network: the DQN / DDQN / PPO / SARSA baseline
family: ann
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
