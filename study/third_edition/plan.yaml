# The reproduction study's third edition: its plan, committed before any of its runs (the commit of this
# file precedes every third-edition run.json's commit; study/README.md tells the editions apart).
#
# Question. Does OSFD beat its baselines when every method gets the same tuning budget? Each method runs at
# its own tuned configuration (osfd_torchrl/conf/tuned/<method>.yaml: the winner of the tuning protocol,
# study/tuning/protocol.yaml, whatever it is), the fixed-leak ablations at OSFD's tuned configuration with
# only the leak changed (study/conf/fixed_leak/). These are new runs at new configurations on new seeds,
# not the second edition's runs topped up.
#
# Seeds. 10 per cell from the start, seeds 0-9, run seed-major within a sweep; no cell gets more seeds
# after a look at its results, and no cell is cut for its results.
#
# Training code. Every run of the edition is made by one training-code version: run.json records its
# digest (training_code, osfd_torchrl/training/provenance.py) and the report refuses a cell whose runs
# differ in it. The edition's digest is its first run's. If the training code must change mid-edition
# (a bug that changes what a run computes), every run made so far is re-run at the new code; none is
# pooled across the change. The edition starts only after the state-bookkeeping work (issue 39) has
# landed, so that no planned change of the training loop falls inside it.
#
# Budget. The second edition's: 50,000 frames per DQN-family run (epsilon 1 -> 0.1 over 25,000), 102,400
# per PPO run; the greedy curve every 5,000 (PPO: 10,240) frames, 5 episodes a point; each env's own
# collection (maze: 16 boards, Pac-Man: 4). At the end of every run, two evaluations on the same 20 boards
# (the run's seed + 10,000): greedy (primary) and epsilon = 0.05 (secondary).
#
# Measures, per run; a cell's value is the mean over its 10 seeds:
#   primary:   final  - the mean return of the 20 greedy evaluation episodes (eval.json: mean)
#   secondary: eps05  - the mean return of the 20 epsilon = 0.05 episodes (eval.json: epsilon_eval.mean)
#              auc    - the greedy curve's mean return over training (trapezoidal over frames / span)
#              late   - the mean greedy return of the curve's points in the last fifth of training
#                       (frames >= 0.8 x total_frames: 40k, 45k, 50k; PPO 81,920, 92,160, 102,400), since
#                       OSFD's greedy policy flipped between success and failure from one point to the next
#
# Orderings judged. The paper's: each pair of OSFD and another method in one env of tables 3(a), 3(b) and 2
# that this plan runs, in the direction of the paper's numbers (study/paper.py: paper_claims), 39 in all:
# table 3(a) maze u_shape, s_shape, spiral, room and Pac-Man mediumClassic, smallGrid, capsuleClassic noise
# 0.1 and 0.5 (all r=1), OSFD against DQN, DRQN and DSQN (snn, T=4): 24; table 3(b) u_shape, s_shape,
# spiral, mediumClassic, OSFD against fixed tau 0.1, 0.5, 0.9: 12; table 2 u_shape, s_shape, mediumClassic,
# OSFD-PPO against PPO: 3. Not judged: capsuleClassic noise 0.3 (3 orderings; the noise claim uses its ends,
# 0.1 and 0.5) and the four DeepMind Lab rows (the tuning had no MiniWorld cell, so no method has a tuned
# configuration there, and in the second edition neither method learned nav_maze_static: both exactly 0).
# Beside them, not counted in the tally: table 1's training-time claims (from the same runs' wall times),
# the radius claim (Maze S and mediumClassic, r = 1, 2, 4; against DQN and DRQN) and the noise claim
# (capsuleClassic noise 0.1 vs 0.5; against DQN and DRQN), each a difference of differences.
#
# Verdicts, per ordering and measure: the 95% Welch t interval of the difference of the two cells' seed
# means (better minus other, as the paper orders them), with the second edition's margins of practical
# equivalence (maze and dmlab 0.01, Pac-Man 10 points: report/stats.py MARGINS):
#   both at chance - each side's 95% Welch interval against the random policy's 100 evaluation episodes
#                    (study's random baseline, same env and evaluation seed) lies within +-margin: neither
#                    method is told apart from acting at random (checked first: it is not a tie of learners)
#   tied           - the interval lies within +-margin
#   supported      - the interval lies above 0
#   contradicted   - the interval lies below 0
#   not resolved   - otherwise
# Resolved = supported + contradicted + tied + both at chance; printed as "resolved orderings: N of 39".
# Holm's correction over the 39 (family-wise 5%) is reported beside the uncorrected verdicts, for the
# primary measure and for eps05. comparison.md shows, ordering by ordering, the second edition's verdict
# beside the third's (greedy and eps05).
#
# Cost and the order of cuts. From the second edition's seconds per run (progress.md; that machine was
# ~1.4x slower than this one's AVX-512 EPYC with two runs at a time) the sweeps below cost, in that
# edition's run-seconds: maze_dqn ~45,000, pacman_dqn ~19,000, tau ~15,000, ppo ~16,000, smallgrid_full
# ~13,000, pacman_noise ~15,000, radius ~103,000 (DRQN at r=4 alone ~72,000): ~226,000 in all, ~28 h of
# that machine at two runs at a time; a tuned batch of 128 or BPTT slices of 16 make a run dearer.
# Re-estimated from the tuned configs' own development runs (study/results/tuning/runs, 2026-12-24, two
# runs at a time, mean of its two machines; per 50k-frame DQN run ann ~75 s, drqn ~355 s, snn ~160 s,
# osfd ~45 s; per PPO run ppo_ann ~140 s, ppo_osfd ~245 s): maze_dqn ~25,400 run-seconds, pacman_dqn
# ~12,700, tau ~5,200, ppo ~11,500, smallgrid_full ~6,400, pacman_noise ~12,700 (~74,000 in all, ~10 h at
# two runs at a time); radius is not measured at tuned configs (r=2 and 4; the second edition's DRQN at r=4
# alone took ~72,000): likely as much again. The sweeps run in the order listed; if the whole plan does not fit,
# cells are cut from the end of the list, whole sweeps at a time, never seeds: radius first, then
# pacman_noise, then smallgrid_full. A cut is stated in the report with the cells it removed.
edition: 3
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
sweeps:  # study/conf/reproduce/<name>.yaml, in run order (cut from the end)
  - ed3_maze_dqn
  - ed3_pacman_dqn
  - ed3_tau
  - ed3_ppo
  - ed3_smallgrid_full
  - ed3_pacman_noise
  - ed3_radius
cut_order: [ed3_radius, ed3_pacman_noise, ed3_smallgrid_full]
evaluation:
  episodes: 20
  epsilon: 0.05
  epsilon_episodes: 20
  seed_offset: 10000
measures:
  primary: final
  secondary: [eps05, auc, late]
  late_fraction: 0.2
judged_orderings: 39
margins: {maze: 0.01, dmlab: 0.01, pacman: 10.0}
level: 0.95
correction: holm
verdicts: [both at chance, tied, supported, contradicted, not resolved]
done_when_resolved_share: 0.75
