# @package _global_
# Paper Fig. S3/S4 (accelerating centred cracks, Gamma(v)): G0/Gamma0 = 2, 3, 4, 6 (one batch), ell0/xi = 1.45,
# H = 300 xi, W = 900 xi, Delta = 0.21, beta = 0.28, a centred seed. torchfrac.analysis.fracture_energy gives the
# inset. 4 x 6.1e6 nodes: a GPU job.
defaults:
  - override /geometry: centered
geometry:
  H: 300.09
  W: 900.06
  seed_length: 30.0
  end_margin: 30.0
load:
  G0_over_Gamma0: [2.0, 3.0, 4.0, 6.0]
material:
  ell0_over_xi: 1.45
time:
  t_end: 1500.0
output:
  interval: 2.0
