defaults:
  - pacman
  - _self_
layout: trickyClassic
label: pacman-trickyClassic
