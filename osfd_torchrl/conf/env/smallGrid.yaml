defaults:
  - pacman
  - _self_
layout: smallGrid
label: pacman-smallGrid
