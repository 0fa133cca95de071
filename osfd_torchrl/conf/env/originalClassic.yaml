defaults:
  - pacman
  - _self_
layout: originalClassic
label: pacman-originalClassic
