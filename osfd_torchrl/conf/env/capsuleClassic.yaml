defaults:
  - pacman
  - _self_
layout: capsuleClassic
label: pacman-capsuleClassic
