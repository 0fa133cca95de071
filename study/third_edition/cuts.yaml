# Sweeps of plan.yaml cut for cost, in its cut_order (whole sweeps, never seeds), each decided from the cost
# of runs before any of the sweep's own runs, never from results; study/reproduce.py refuses a cut out of that
# order or of a sweep with finished runs, and states every cut with its cells in progress.md and comparison.md.
- sweep: ed3_radius
  decided: 2026-12-25
  why: >-
    It costs as much as the rest of the edition together. Its cells (r=2 and 4 on Maze S and mediumClassic,
    DQN, DRQN and OSFD) took 102,650 run-seconds at 10 seeds in the second edition (its per-run means in
    study/results/reproduction/progress.md; DRQN at r=4 ~3,600 s a run), ~14 h of two runs at a time; the
    third edition's tuned runs cost about what the second's did (Maze S DRQN 441 s a run against 447 s, on
    another machine).
    The sweeps before it need ~13 h more at the second edition's per-run costs (ed3_maze_dqn 98 runs left of
    160 on 2026-12-25 at ~30 runs an hour), after the restart at training code sha256:f26e5fbaeee0dbde
    re-made 160 runs. The radius claim is not one of the paper's table orderings the edition counts
    (resolved orderings: N of 39); it stays judged by the second edition only. pacman_noise and
    smallgrid_full, next in cut_order, are kept for now and decided by the same rule before their runs.
