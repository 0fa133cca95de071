defaults:
  - pacman
  - _self_
layout: smallClassic
label: pacman-smallClassic
