# Recurrent baseline: the last hidden FC layer replaced by TorchRL's LSTMModule (DRQN / DDRQN)
family: drqn
backbone: auto                # auto: the env's choice (image for dmlab, mlp otherwise) | mlp | grid | image
hidden_sizes: [512, 512]
