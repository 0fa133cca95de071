defaults:
  - maze
  - _self_
task: room
label: maze-room
