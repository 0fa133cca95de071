# @package _global_
# Third edition (study/third_edition/plan.yaml): the radius claim (OSFD's lead largest under the smallest window): Maze S and mediumClassic at r=2 and 4 (r=1: ed3_maze_dqn, ed3_pacman_dqn), against DQN and DRQN.
defaults:
  - _ed3
hydra:
  sweeper:
    params:
      env: s_shape,mediumClassic
      env.radius: 2,4
      +tuned: ann,drqn,osfd
      seed: range(10)
