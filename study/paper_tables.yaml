# The paper's numbers that the study is judged against (docs: study/README.md), one row per table cell.
# env and method are the report's labels (osfd_torchrl/report/collect.py): the paper's DQN, DRQN, DSQN and
# OSFD-DQN are dqn-ann, dqn-drqn, dqn-snn (T=4) and dqn-osfd; its PPO and OSFD-PPO ppo-ann and ppo-osfd.
# final_return: the final policy's mean (and std where the paper gives one) over the paper's 10 seeds.
# The paper's Pac-Man rows of table 3(a) are read as radius 1. The DeepMind Lab rows are compared with our
# MiniWorld stand-ins (osfd_torchrl/envs/dmlab), not the same tasks or scales.
final_return:
  - {table: "3(a)", env: "maze-u_shape r=1", method: "dqn-ann", mean: 0.936, std: 0.015}
  - {table: "3(a)", env: "maze-u_shape r=1", method: "dqn-drqn", mean: 0.309, std: 0.26}
  - {table: "3(a)", env: "maze-u_shape r=1", method: "dqn-snn (T=4)", mean: 0.014, std: 0.001}
  - {table: "3(a)", env: "maze-u_shape r=1", method: "dqn-osfd", mean: 1.021, std: 0.015}
  - {table: "3(a)", env: "maze-s_shape r=1", method: "dqn-ann", mean: 0.945, std: 0.031}
  - {table: "3(a)", env: "maze-s_shape r=1", method: "dqn-drqn", mean: 0.65, std: 0.128}
  - {table: "3(a)", env: "maze-s_shape r=1", method: "dqn-snn (T=4)", mean: 0.927, std: 0.026}
  - {table: "3(a)", env: "maze-s_shape r=1", method: "dqn-osfd", mean: 0.999, std: 0.003}
  - {table: "3(a)", env: "maze-spiral r=1", method: "dqn-ann", mean: 0.89, std: 0.017}
  - {table: "3(a)", env: "maze-spiral r=1", method: "dqn-drqn", mean: 0.668, std: 0.208}
  - {table: "3(a)", env: "maze-spiral r=1", method: "dqn-snn (T=4)", mean: 0.864, std: 0.016}
  - {table: "3(a)", env: "maze-spiral r=1", method: "dqn-osfd", mean: 1.027, std: 0.004}
  - {table: "3(a)", env: "maze-room r=1", method: "dqn-ann", mean: 0.653, std: 0.175}
  - {table: "3(a)", env: "maze-room r=1", method: "dqn-drqn", mean: 0.732, std: 0.251}
  - {table: "3(a)", env: "maze-room r=1", method: "dqn-snn (T=4)", mean: 0.682, std: 0.124}
  - {table: "3(a)", env: "maze-room r=1", method: "dqn-osfd", mean: 0.781, std: 0.081}
  - {table: "3(a)", env: "pacman-smallGrid r=1", method: "dqn-ann", mean: -436.44, std: 14.56}
  - {table: "3(a)", env: "pacman-smallGrid r=1", method: "dqn-drqn", mean: -420.33, std: 27.93}
  - {table: "3(a)", env: "pacman-smallGrid r=1", method: "dqn-snn (T=4)", mean: -459.91, std: 33.74}
  - {table: "3(a)", env: "pacman-smallGrid r=1", method: "dqn-osfd", mean: -272.91, std: 35.34}
  - {table: "3(a)", env: "pacman-mediumClassic r=1", method: "dqn-ann", mean: -11.63, std: 16.73}
  - {table: "3(a)", env: "pacman-mediumClassic r=1", method: "dqn-drqn", mean: 13.22, std: 58.29}
  - {table: "3(a)", env: "pacman-mediumClassic r=1", method: "dqn-snn (T=4)", mean: -29.75, std: 4.63}
  - {table: "3(a)", env: "pacman-mediumClassic r=1", method: "dqn-osfd", mean: 125.97, std: 8.3}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.1", method: "dqn-ann", mean: -468.83, std: 1.78}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.1", method: "dqn-drqn", mean: -461.63, std: 18.44}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.1", method: "dqn-snn (T=4)", mean: -469.05, std: 5.72}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.1", method: "dqn-osfd", mean: -458.26, std: 1.79}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.3", method: "dqn-ann", mean: -461.55, std: 0.53}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.3", method: "dqn-drqn", mean: -442.72, std: 8.06}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.3", method: "dqn-snn (T=4)", mean: -455.99, std: 0.23}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.3", method: "dqn-osfd", mean: -459.23, std: 0.62}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.5", method: "dqn-ann", mean: -492.57, std: 0.72}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.5", method: "dqn-drqn", mean: -522.1, std: 15.89}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.5", method: "dqn-snn (T=4)", mean: -471.49, std: 0.03}
  - {table: "3(a)", env: "pacman-capsuleClassic r=1 noise=0.5", method: "dqn-osfd", mean: -474.12, std: 1.16}
  - {table: "3(b)", env: "maze-s_shape r=1", method: "dqn-osfd_fixed (tau=0.1)", mean: 0.913, std: null}
  - {table: "3(b)", env: "maze-s_shape r=1", method: "dqn-osfd_fixed (tau=0.5)", mean: 0.961, std: null}
  - {table: "3(b)", env: "maze-s_shape r=1", method: "dqn-osfd_fixed (tau=0.9)", mean: 0.935, std: null}
  - {table: "3(b)", env: "maze-u_shape r=1", method: "dqn-osfd_fixed (tau=0.1)", mean: 0.841, std: null}
  - {table: "3(b)", env: "maze-u_shape r=1", method: "dqn-osfd_fixed (tau=0.5)", mean: 0.952, std: null}
  - {table: "3(b)", env: "maze-u_shape r=1", method: "dqn-osfd_fixed (tau=0.9)", mean: 0.901, std: null}
  - {table: "3(b)", env: "maze-spiral r=1", method: "dqn-osfd_fixed (tau=0.1)", mean: 0.878, std: null}
  - {table: "3(b)", env: "maze-spiral r=1", method: "dqn-osfd_fixed (tau=0.5)", mean: 0.967, std: null}
  - {table: "3(b)", env: "maze-spiral r=1", method: "dqn-osfd_fixed (tau=0.9)", mean: 0.894, std: null}
  - {table: "3(b)", env: "pacman-mediumClassic r=1", method: "dqn-osfd_fixed (tau=0.1)", mean: 87.29, std: 4.88}
  - {table: "3(b)", env: "pacman-mediumClassic r=1", method: "dqn-osfd_fixed (tau=0.5)", mean: 108.41, std: 5.2}
  - {table: "3(b)", env: "pacman-mediumClassic r=1", method: "dqn-osfd_fixed (tau=0.9)", mean: 95.98, std: 13.45}
  - {table: "2", env: "maze-s_shape r=1", method: "ppo-ann", mean: 2.374, std: 0.311}
  - {table: "2", env: "maze-s_shape r=1", method: "ppo-osfd", mean: 2.988, std: 0.012}
  - {table: "2", env: "maze-u_shape r=1", method: "ppo-ann", mean: 1.64, std: 0.225}
  - {table: "2", env: "maze-u_shape r=1", method: "ppo-osfd", mean: 2.031, std: 0.078}
  - {table: "2", env: "pacman-mediumClassic r=1", method: "ppo-ann", mean: 643.75, std: 37.12}
  - {table: "2", env: "pacman-mediumClassic r=1", method: "ppo-osfd", mean: 695.81, std: 35.06}
  - {table: "2", env: "dmlab-nav_maze_random_goal", method: "ppo-ann", mean: 23.42, std: 5.83}
  - {table: "2", env: "dmlab-nav_maze_random_goal", method: "ppo-osfd", mean: 25.77, std: 3.75}
  - {table: "2", env: "dmlab-nav_maze_static", method: "ppo-ann", mean: 42.81, std: 18.51}
  - {table: "2", env: "dmlab-nav_maze_static", method: "ppo-osfd", mean: 51.2, std: 5.91}
  - {table: "2", env: "dmlab-seekavoid_arena", method: "ppo-ann", mean: 65.65, std: 7.58}
  - {table: "2", env: "dmlab-seekavoid_arena", method: "ppo-osfd", mean: 64.88, std: 2.21}
  - {table: "2", env: "dmlab-stairway_to_melon", method: "ppo-ann", mean: 128.54, std: 21.92}
  - {table: "2", env: "dmlab-stairway_to_melon", method: "ppo-osfd", mean: 142.24, std: 18.7}
# table 1: training time in hours to the paper's end of training, per method
training_hours:
  - {env: "pacman-mediumClassic r=1", method: "dqn-ann", hours: 5.8}
  - {env: "pacman-mediumClassic r=1", method: "dqn-drqn", hours: 8.2}
  - {env: "pacman-mediumClassic r=1", method: "dqn-snn (T=4)", hours: 12.6}
  - {env: "pacman-mediumClassic r=1", method: "dqn-osfd", hours: 3.7}
  - {env: "maze-s_shape r=1", method: "dqn-ann", hours: 3.1}
  - {env: "maze-s_shape r=1", method: "dqn-drqn", hours: 5.9}
  - {env: "maze-s_shape r=1", method: "dqn-snn (T=4)", hours: 9.7}
  - {env: "maze-s_shape r=1", method: "dqn-osfd", hours: 2.4}
# table 1: energy per decision in microjoules, the same for every environment
energy_uj:
  - {method: "dqn-ann", uj: 2.85}
  - {method: "dqn-drqn", uj: 7.68}
  - {method: "dqn-snn (T=4)", uj: 0.336}
  - {method: "dqn-osfd", uj: 0.084}
