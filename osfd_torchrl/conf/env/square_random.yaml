defaults:
  - maze
  - _self_
task: square_random
label: maze-square_random
