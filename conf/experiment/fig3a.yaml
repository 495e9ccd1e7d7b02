# @package _global_
# Paper Fig. 3a: v/c_s against d/H for several loads at ell0/xi = 0.29, H = W = 300 (one batch).
defaults:
  - override /noise: quenched
geometry:
  H: 300.09
  W: 300.09
  crack_tip: 0.5
  end_margin: 20.0
load:
  G0_over_Gamma0: [1.8, 2.2, 2.6, 3.0]
material:
  ell0_over_xi: 0.29
time:
  t_end: 1500.0
output:
  interval: 2.0
