# @package _global_
# Paper Fig. 2 / S1 parameters in a fixed strip (no treadmill yet): ell0/xi = 0.29, H = 300, W = 900,
# G0/Gamma0 = 2.6, Delta = 0.21, beta = 0.28, with seeded noise to let the oscillatory instability start.
# About 6.1e6 nodes: a GPU job.
defaults:
  - override /noise: quenched
geometry:
  H: 300.09
  W: 900.06
  crack_tip: 0.5
  end_margin: 30.0
load:
  G0_over_Gamma0: 2.6
material:
  ell0_over_xi: 0.29
time:
  t_end: 3000.0
output:
  interval: 2.0
  snapshot_times: [500.0, 1000.0, 1500.0, 2000.0]
