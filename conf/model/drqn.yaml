# Recurrent baseline: the last hidden FC layer replaced by TorchRL's LSTMModule (DRQN / DDRQN)
family: drqn
backbone: mlp
hidden_sizes: [512, 512]
