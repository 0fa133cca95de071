defaults:
  - pacman
  - _self_
layout: trappedClassic
label: pacman-trappedClassic
