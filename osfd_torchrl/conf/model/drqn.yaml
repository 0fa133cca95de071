# Recurrent baseline: the last hidden FC layer replaced by an LSTM (LeanLSTMModule, TorchRL LSTMModule's contract; DRQN / DDRQN)
family: drqn
backbone: auto                # auto: the env's choice (grid on maze/Pac-Man, image on dmlab, else mlp) | mlp | grid | image
hidden_sizes: [512, 512]
