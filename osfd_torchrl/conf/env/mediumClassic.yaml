defaults:
  - pacman
  - _self_
layout: mediumClassic
label: pacman-mediumClassic
