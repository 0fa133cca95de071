defaults:
  - maze
  - _self_
task: g1
label: maze-g1
