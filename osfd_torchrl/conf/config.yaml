# python -m osfd_torchrl.train [algo=dqn|ddqn|sarsa|ppo] [model=...] [env=...] [key=value ...]
# Every value is checked before anything is built (osfd_torchrl/training/validate.py): a bad one stops the
# run with one line, `error: <key>=<value>: <what is allowed>`, and exit status 2.
defaults:
  - _self_                   # first: a group may set keys outside its own package (algo=ppo sets collector.*)
  - algo: dqn
  - model: osfd
  - env: u_shape

seed: 0                      # 0 .. 2**32 - 1
total_frames: 20000          # environment steps (decisions) to train for
device: cpu                  # cpu | cuda | cuda:N | auto (cuda where available; config.yaml records the pick):
                             # networks, losses, replay storage and batches there, the envs on the cpu
threads: 1                   # torch intra-op threads per run (seeds run as parallel processes)
check_finite: true           # stop at the first NaN/inf in a collected batch, a loss or a gradient norm

collector:                   # algo=ppo sets these two itself: its batch is [algo.num_envs, algo.rollout_len]
  frames_per_batch: 100      # frames collected between rounds of updates (rounded up to a multiple of num_envs)
  num_envs: ${oc.select:env.num_envs,1}  # envs stepped together: the env's default (maze: 16 boards of one
                             # BatchedMazeEnv), else 1 (pacman: a batched engine; gym ids: one SyncVectorEnv)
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
  interval: 0                # frames between evaluations during training, into eval_curve.csv (0: none)
  curve_episodes: 5          # deterministic episodes per point of that curve
  max_steps: null            # per-episode cap (null: the env's own limit)
  video: false               # true: one GIF per evaluation episode in <run>/videos/ (maze, pacman, dmlab)
  epsilon_episodes: 0        # >0: that many more episodes of the final policy acting epsilon-greedily on the same
  epsilon: 0.05              # evaluation boards (DQN's protocol: 0.05), eval.json's epsilon_eval (0: none)

resume: null                 # true: continue the run in hydra.run.dir; or a run directory (its config.yaml is the config)

hydra:
  job:
    chdir: false
  job_logging:
    handlers:
      file:
        delay: true  # train.log opens at its first line: a read-only run directory gets our one-line error
  run:  # resume=<dir>: that directory (osfd_torchrl/train.py registers the osfd_* resolvers)
    dir: ${osfd_run_dir:${resume},outputs/${env.label}/${algo.name}-${model.family}/seed${seed}-${now:%Y%m%d-%H%M%S}}
  output_subdir: ${osfd_hydra_subdir:${resume}}  # .hydra/ for a new run; a resume leaves the run's as it was
  sweep:
    dir: multirun/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.override_dirname}
