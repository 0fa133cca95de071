# @package _global_
# The paper's radius question on mediumClassic: ann, drqn and osfd at radius 2, 3 and 4 (radius 1:
# pacman_dqn). The claim: OSFD's advantage is largest under the smallest window. (The paper's r=2 rows
# are DDQN/PPO columns of table 2, not DQN ones: the T=4 SNN is in no radius claim, so not run here.)
defaults:
  - _dqn
hydra:
  sweeper:
    params:
      env: mediumClassic
      env.radius: 2,3,4
      model: drqn,ann,osfd
      seed: range(5)
