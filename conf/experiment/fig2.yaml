# @package _global_
# Paper Fig. 2 / S1 (onset of the oscillatory instability): ell0/xi = 0.29, G0/Gamma0 = 2.6 (eps_yy = 3.62 %),
# H = 300 xi, W = 900 xi, Delta = 0.21 xi, beta = 0.28, treadmill (Methods), quenched noise to start the
# instability. 6.1e6 nodes: a GPU job (about 2.6e11 cell-updates per 1000 tau). On 2 CPU cores: fig2_small.
defaults:
  - override /geometry: treadmill
  - override /noise: quenched
geometry:
  H: 300.09
  W: 900.06
  tip_window: 0.5
  end_margin: 30.0
load:
  G0_over_Gamma0: 2.6
material:
  ell0_over_xi: 0.29
time:
  t_end: 3000.0
output:
  interval: 2.0
  snapshot_interval: 250.0
