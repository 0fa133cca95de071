# The tuning protocol: every method's open choices picked the same way, fixed before any of its runs
# (committed before the first trial's run.json; python benchmarks/tune.py runs it in parts).
#
# Design. Each method gets the same number of configurations (8 for the DQN family, 4 for PPO): a
# two-level factorial design over its open choices, full where a method has 3 factors, a regular
# fraction (2^(k-p): a generated factor is "+" where an odd number of its generators are) where it has
# more, so that both levels of every factor are tried equally often and trial 0 has every factor at "-". The shared factors are what every method gets: the learning rate (the paper's
# and half of it), the target update (the paper's hard copy every 100 updates, or Polyak with tau 0.005)
# and the batch (the paper's 32, or 128): the levers the policy-churn literature names (Schaul et al.,
# NeurIPS 2022). Level "-" is the library's default (for the shared factors: the paper's table 6, as the
# second edition ran; for OSFD's leak: the default reading, psi=synaptic with cos_center 0.5).
#
# Cells and seeds. Development cells only (Maze S r=1, Maze room r=1, Pac-Man mediumClassic r=1 for the
# DQN family; Maze S and mediumClassic for PPO) and development seeds 100 and 101, which no study edition
# uses (the third edition's are 0-9). Every trial runs on every cell and seed.
#
# Objective (higher is better), per trial: the mean over its cells and seeds of the normalised AUC of
# the greedy evaluation return (eval_curve.csv, trapezoidal over frames / frame span), each cell
# normalised as (AUC - low) / (high - low) with the fixed bounds below: the lowest and highest final
# greedy return any method's run reached on that cell in the second edition (645 runs), so that a
# maze (returns -0.02 .. 1) and Pac-Man (hundreds of points) weigh alike. Reported beside it, not in
# it: the greedy curve's spread over the last half of training (std of its points, normalised alike:
# a configuration that learns and then churns shows a high spread), the final greedy return, and the
# random policy's normalised return per cell. The winner is the trial with the highest objective; a tie
# (equal to 3 decimals) goes to the lower late-half spread, then the lower trial index. The winners
# become conf/tuned/<method>.yaml, whatever they are (adapting leak or not); the fixed-leak ablations of
# the third edition take OSFD's winner with only the leak changed.
cells:
  dqn:
    - env=s_shape
    - env=room
    - env=mediumClassic
  ppo:
    - env=s_shape
    - env=mediumClassic
seeds: [100, 101]
bounds:  # cell -> [low, high]: second edition, r=1, min / max final greedy return over every method's runs
  env=s_shape: [-0.02, 0.99885]
  env=room: [-0.02, 0.99936]
  env=mediumClassic: [-514.6, 80.45]
random:  # the random policy's mean return (second edition, 100 episodes): reported normalised, not used
  env=s_shape: 0.748
  env=room: 0.778
  env=mediumClassic: -481.55
levels:  # factor -> [level "-", level "+"] as overrides
  lr: [algo.lr=2.0e-4, algo.lr=1.0e-4]
  target: [algo.target_update=hard, algo.target_update=soft]
  batch: [algo.batch_size=32, algo.batch_size=128]
  slices: ["algo.replay.slice_len=8 algo.replay.burn_in=2", "algo.replay.slice_len=16 algo.replay.burn_in=4"]
  init: [model.init=default, model.init=firing]
  psi: [model.psi=synaptic, model.psi=input]
  map: ["model.beta=5.0 model.cos_center=0.5", "model.beta=20.0 model.cos_center=0.9"]
  range: [model.tau_max=0.9, model.tau_max=0.5]
  actor_lr: [algo.actor_lr=1.0e-4, algo.actor_lr=3.0e-4]
  entropy: [algo.entropy_coeff=0.01, algo.entropy_coeff=0.001]
methods:  # name -> sweep (conf/reproduce/<sweep>.yaml), cells, fixed overrides, factors, generators
  ann:
    sweep: tune_dqn
    cells: dqn
    fixed: [model=ann]
    factors: [lr, target, batch]
  drqn:
    sweep: tune_dqn
    cells: dqn
    fixed: [model=drqn]
    factors: [lr, target, batch]
    generated: {slices: [lr, target, batch]}   # slices from lr, target, batch (2^(4-1), resolution IV)
  snn:
    sweep: tune_dqn
    cells: dqn
    fixed: [model=snn]
    factors: [lr, target, batch]
    generated: {init: [lr, target, batch]}
  osfd:
    sweep: tune_dqn
    cells: dqn
    fixed: [model=osfd]
    factors: [lr, target, batch]
    generated:                                  # 2^(7-4), resolution III: main effects only
      init: [lr, target]
      psi: [lr, batch]
      map: [target, batch]
      range: [lr, target, batch]
  ppo_ann:
    sweep: tune_ppo
    cells: ppo
    fixed: [algo=ppo, model=ann]
    factors: [actor_lr, entropy]
  ppo_osfd:
    sweep: tune_ppo
    cells: ppo
    fixed: [algo=ppo, model=osfd]
    factors: [actor_lr, entropy]
    generated: {init: [actor_lr, entropy]}      # 2^(3-1)
