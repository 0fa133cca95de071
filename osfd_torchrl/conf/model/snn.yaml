# Vanilla directly-trained SNN (DSQN / SNN-PPO): T steps per decision, state reset every decision
defaults:
  - _lif
  - _self_
family: snn
time_steps: 4
tau: 0.5
