# Spiking, one step per decision, membrane zeroed every step (activation-quantized ANN, paper fig. 1c)
defaults:
  - _lif
  - _self_
family: qann
