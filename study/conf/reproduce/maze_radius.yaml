# @package _global_
# The paper's radius question on one maze (S-shape): ann, drqn and osfd at radius 2, 3 and 4 (radius 1:
# maze_dqn). The claim: OSFD's advantage is largest under the smallest window.
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: s_shape
      env.radius: 2,3,4
      model: drqn,ann,osfd
      seed: range(5)
