# @package _global_
# Paper Fig. 3a: v/c_s against d/H for several loads (one batch) at ell0/xi = 0.29; H = W = 300 xi, Delta = 0.21,
# beta = 0.28, treadmill. The legend's load values are not in the text; these span the range the text names
# (instability after a longer distance at lower load, none at the lowest). 4 x 2.0e6 nodes: a GPU job.
defaults:
  - override /geometry: treadmill
  - override /noise: quenched
geometry:
  H: 300.09
  W: 300.09
  tip_window: 0.5
  end_margin: 20.0
load:
  G0_over_Gamma0: [1.8, 2.2, 2.6, 3.0]
material:
  ell0_over_xi: 0.29
time:
  t_end: 3000.0
output:
  interval: 2.0
