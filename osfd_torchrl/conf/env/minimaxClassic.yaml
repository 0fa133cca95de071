defaults:
  - pacman
  - _self_
layout: minimaxClassic
label: pacman-minimaxClassic
