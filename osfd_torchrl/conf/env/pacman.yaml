# Pac-Man on our engine; env=pacman is mediumClassic unless env.layout=...
kind: pacman
layout: mediumClassic
label: pacman-${env.layout}
radius: 1                    # 1..4 (null: the full board)
noise: 0.0                   # observation noise p in [0, 1), see the README's noise model
ghost_policy: random         # random | directional
max_steps: 500
backbone: grid               # what model.backbone=auto resolves to: the paper's DQN grid net (table 6)
num_envs: 4                  # DQN/DDQN/SARSA collect from 4 boards (collector.num_envs); 16 learned less per frame
                             # with the mlp net, 4 as much as 1 with the grid net (README, "Vectorized collection")
options: {}
