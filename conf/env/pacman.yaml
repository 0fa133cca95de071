# Pac-Man on our engine; env=pacman is mediumClassic unless env.layout=...
kind: pacman
layout: mediumClassic
label: pacman-${env.layout}
radius: 1                    # 1..4 (null: the full board)
noise: 0.0                   # observation noise p in [0, 1), see the README's noise model
ghost_policy: random         # random | directional
max_steps: 500
options: {}
