defaults:
  - pacman
  - _self_
layout: contestClassic
label: pacman-contestClassic
