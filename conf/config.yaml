# python -m osfd_torchrl.train [algo=dqn|ddqn|sarsa|ppo] [model=...] [env=...] [key=value ...]
defaults:
  - algo: dqn
  - model: osfd
  - env: u_shape
  - _self_

seed: 0
total_frames: 20000          # environment steps (decisions) to train for
device: cpu
threads: 1                   # torch intra-op threads per run (seeds run as parallel processes)

collector:
  frames_per_batch: 100      # frames collected between rounds of updates
  num_envs: 1                # DQN/DDQN/SARSA: envs stepped together (gym ids: one SyncVectorEnv; pacman: batched)
  workers: 1                 # >1: TorchRL MultiSyncCollector over that many processes

logger:
  backend: csv               # csv | tensorboard | wandb (wandb runs offline)
  log_interval: 1000         # frames between metrics rows
  progress: true             # tqdm progress bar

checkpoint:
  interval: 5000             # frames between checkpoints (0: only at the end)
  replay_buffer: false       # also save the replay buffer
eval:
  episodes: 20               # final deterministic evaluation of the last policy
  max_steps: null            # per-episode cap (null: the env's own limit)

resume: null                 # true: continue the run in hydra.run.dir; or a run directory
debug:
  stop_after_frames: null    # simulate a crash (hard exit) after this many frames (tests)

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${env.label}/${algo.name}-${model.family}/seed${seed}-${now:%Y%m%d-%H%M%S}
  sweep:
    dir: multirun/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.override_dirname}
