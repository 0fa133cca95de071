# @package _global_
# Paper table 2, DeepMind Lab rows, on the MiniWorld stand-ins: PPO vs OSFD-PPO with the image net.
# Software-rendered 3D and the image net cost ~30 ms a trained frame and ~10 ms an evaluated one here,
# so this is a token budget that fits beside the rest of the study: 2 PPO batches of 4 envs x 64 steps,
# episodes capped at 100 decisions (training and evaluation alike). It shows the pipeline and the
# untrained-regime numbers, not the paper's trained agents.
defaults:
  - /reproduce/first_edition/_budget
total_frames: 512
algo:
  num_envs: 4
env:
  max_steps: 100
hydra:
  sweeper:
    params:
      algo: ppo
      env: dmlab_nav_static,dmlab_nav_random_goal,dmlab_seekavoid,dmlab_stairway
      model: ann,osfd
      seed: range(5)
