# Pac-Man on our engine; env=pacman is mediumClassic unless env.layout=...
kind: pacman
layout: mediumClassic
label: pacman-${env.layout}
radius: 1                    # 1..4 (null: the full board)
noise: 0.0                   # observation noise p in [0, 1), see the README's noise model
ghost_policy: random         # random | directional
max_steps: 500
backbone: grid               # what model.backbone=auto resolves to: the paper's DQN grid net (table 6)
num_envs: 1                  # DQN/DDQN/SARSA: one board by default; 16 (collector.num_envs=16) is 2.2x faster but
                             # learned less per frame at 20k frames (README, "Vectorized collection")
options: {}
