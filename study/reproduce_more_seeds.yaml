# The study's second stage (issue 14: "5 seeds per cell at least; 10 where a claim stays unresolved"):
# the cells of the 20 paper orderings that were "not resolved" at the sweeps' own 5 seeds, taken to
# `seeds` seeds. Chosen once, from comparison.md at 500 runs (commit 41ebddf), before any of these
# extra seeds ran, and not revised as they land (no stopping when an interval clears). comparison.md
# shows each ordering's verdict at seeds 0-4 beside the one at all seeds: the second look is visible.
# study/reproduce.py runs these after every sweep's own seeds, seed by seed across all the cells.
# A cell is named as progress.md names it (its overrides sorted, without the seed).
seeds: 10
cells:
  maze_dqn:  # OSFD-DQN > DRQN on S, spiral and room (tables 3(a), 1)
    - env=s_shape,model=drqn
    - env=s_shape,model=osfd
    - env=spiral,model=drqn
    - env=spiral,model=osfd
    - env=room,model=drqn
    - env=room,model=osfd
  maze_tau:  # OSFD-DQN > fixed leak (table 3(b)): S at tau 0.9, spiral at 0.1 and 0.5
    - env=s_shape,model.tau=0.9,model=osfd_fixed
    - env=spiral,model.tau=0.1,model=osfd_fixed
    - env=spiral,model.tau=0.5,model=osfd_fixed
  pacman_dqn:  # OSFD-DQN > DQN and > DRQN on mediumClassic
    - env=mediumClassic,model=ann
    - env=mediumClassic,model=drqn
    - env=mediumClassic,model=osfd
  pacman_tau:  # OSFD-DQN > fixed leak 0.9 on mediumClassic
    - env=mediumClassic,model.tau=0.9,model=osfd_fixed
  pacman_noise:  # capsuleClassic at noise 0.1, 0.3, 0.5: nine orderings over the four methods
    - env.noise=0.1,env=capsuleClassic,model=ann
    - env.noise=0.1,env=capsuleClassic,model=drqn
    - env.noise=0.1,env=capsuleClassic,model=snn
    - env.noise=0.1,env=capsuleClassic,model=osfd
    - env.noise=0.3,env=capsuleClassic,model=ann
    - env.noise=0.3,env=capsuleClassic,model=drqn
    - env.noise=0.3,env=capsuleClassic,model=snn
    - env.noise=0.3,env=capsuleClassic,model=osfd
    - env.noise=0.5,env=capsuleClassic,model=ann
    - env.noise=0.5,env=capsuleClassic,model=drqn
    - env.noise=0.5,env=capsuleClassic,model=snn
    - env.noise=0.5,env=capsuleClassic,model=osfd
  ppo:  # OSFD-PPO > PPO on mediumClassic (table 2)
    - algo=ppo,env=mediumClassic,model=ann
    - algo=ppo,env=mediumClassic,model=osfd
  dmlab_ppo:  # PPO > OSFD-PPO on seekavoid_arena (table 2)
    - algo=ppo,env=dmlab_seekavoid,model=ann
    - algo=ppo,env=dmlab_seekavoid,model=osfd
