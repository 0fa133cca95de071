# @package _global_
# The third edition's fixed-leak ablation (paper table 3(b), OSFD w/o REPC): OSFD's tuned config with
# only the leak changed, to a constant tau = 0.1 (tau_min = tau_max: the adaptive map is then that constant
# exactly, and every other tuned setting stays as OSFD's winner has it).
model:
  tau_min: 0.1
  tau_max: 0.1
