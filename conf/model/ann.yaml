# ReLU network: the DQN / DDQN / PPO / SARSA baseline
family: ann
backbone: mlp
hidden_sizes: [512, 512]
