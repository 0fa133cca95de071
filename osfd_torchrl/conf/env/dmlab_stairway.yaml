defaults:
  - dmlab
  - _self_
level: stairway_to_melon
