# @package _global_
# Paper Fig. 4a: wavelength lambda against Gamma(v_c)/mu for ell0/xi from 0.15 to 2.9 (one batch), otherwise
# as Fig. 3 (H = W = 300 xi, Delta = 0.21, beta = 0.28, treadmill). The text gives no load for this panel;
# G0/Gamma0 = 2.6 (Fig. 2's) brings every member past v_c. 5 x 2.0e6 nodes: a GPU job.
defaults:
  - override /geometry: treadmill
  - override /noise: quenched
geometry:
  H: 300.09
  W: 300.09
  tip_window: 0.5
  end_margin: 20.0
load:
  G0_over_Gamma0: 2.6
material:
  ell0_over_xi: [0.15, 0.29, 0.58, 1.45, 2.9]
time:
  t_end: 3000.0
output:
  interval: 2.0
