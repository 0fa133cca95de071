# OSFD without the adaptive leak (paper: OSFD w/o REPC), tau 0.1 / 0.5 / 0.9
defaults:
  - _lif
  - _self_
family: osfd_fixed
tau: 0.5
