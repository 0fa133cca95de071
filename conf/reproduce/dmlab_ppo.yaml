# @package _global_
# Paper table 2, DeepMind Lab rows, on the MiniWorld stand-ins: PPO vs OSFD-PPO with the image net.
# Software-rendered 3D and the image net cost ~30 ms a trained frame here, so this is a very small budget:
# 2 PPO batches, episodes capped at 150 decisions (training and evaluation alike).
defaults:
  - _budget
total_frames: 1024             # 2 batches of 8 envs x 64 steps
env:
  max_steps: 150
hydra:
  sweeper:
    params:
      algo: ppo
      env: dmlab_nav_static,dmlab_nav_random_goal,dmlab_seekavoid,dmlab_stairway
      model: ann,osfd
      seed: range(5)
