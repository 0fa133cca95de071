defaults:
  - dqn
  - _self_
name: ddqn
double: true
