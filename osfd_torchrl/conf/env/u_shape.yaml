defaults:
  - maze
  - _self_
task: u_shape
label: maze-u_shape
