# MuJoCo maze (Gymnasium-Robotics PointMaze physics); env=maze is env=u_shape unless env.task=...
kind: maze
task: u_shape
label: maze-${env.task}
radius: 1                    # observation radius 1..4 (null: the full map)
frame_skip: 25               # physics steps per decision
n_actions: 4                 # 4 or 8 compass moves
max_steps: null              # decisions per episode (null: the task's default)
visited: false
backbone: grid               # what model.backbone=auto resolves to: the paper's DQN grid net (table 6)
num_envs: 16                 # DQN/DDQN/SARSA collect from 16 boards of one BatchedMazeEnv (collector.num_envs)
options: {}
