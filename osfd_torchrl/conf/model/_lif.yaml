# Defaults shared by the spiking families (qann, snn, osfd_fixed, osfd): each extends this file
# (defaults: [_lif, _self_]) and sets its family and its own keys, as algo/ddqn.yaml extends dqn.
family: ???                   # set by the family's file (model=_lif alone is not a model)
backbone: auto                # auto: the env's choice (grid on maze/Pac-Man, image on dmlab, else mlp) | mlp | grid | image
hidden_sizes: [512, 512]
threshold: 1.0                # firing threshold theta (> 0)
surrogate: atan               # atan | sigmoid: the spike's surrogate gradient
detach_reset: false           # true: no gradient through the soft reset
backend: auto                 # auto (fused C++ kernel where it can run) | reference (PyTorch) | fused (docs/design.md §6)
synapse_backend: auto         # auto (cost model per call) | dense | event: the spiking synapses of a fused acting step
init: default                 # default (PyTorch's) | firing: each synapse scaled on 256 random-policy observations so init_rate of its layer fires
init_rate: 0.1                # init=firing: the fraction of each layer's neurons that fire on a fresh step
