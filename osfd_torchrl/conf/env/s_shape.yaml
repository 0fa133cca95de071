defaults:
  - maze
  - _self_
task: s_shape
label: maze-s_shape
