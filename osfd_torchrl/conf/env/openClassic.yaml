defaults:
  - pacman
  - _self_
layout: openClassic
label: pacman-openClassic
