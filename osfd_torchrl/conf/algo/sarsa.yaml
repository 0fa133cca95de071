# SARSA: target r + gamma * Q_target(s', a') with a' the action actually taken next (own loss)
defaults:
  - dqn
  - _self_
name: sarsa
