# @package _global_
# Paper Fig. 3b: as Fig. 3a at ell0/xi = 1.45 (v_c a few % higher, above c_R = 0.933 c_s); H = W = 300 xi, Delta = 0.21,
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
  G0_over_Gamma0: [2.0, 2.5, 3.0, 3.5]
material:
  ell0_over_xi: 1.45
time:
  t_end: 3000.0
output:
  interval: 2.0
