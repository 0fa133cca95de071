defaults:
  - maze
  - _self_
task: g2
label: maze-g2
