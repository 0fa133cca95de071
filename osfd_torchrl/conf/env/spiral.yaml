defaults:
  - maze
  - _self_
task: spiral
label: maze-spiral
