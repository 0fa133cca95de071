defaults:
  - dmlab
  - _self_
level: nav_maze_random_goal
