defaults:
  - dmlab
  - _self_
level: seekavoid_arena
