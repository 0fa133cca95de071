defaults:
  - pacman
  - _self_
layout: mediumGrid
label: pacman-mediumGrid
