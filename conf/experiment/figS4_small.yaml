# @package _global_
# figS4 on 2 CPU cores (about 15 min, 4 x 109k nodes): centred cracks at G0/Gamma0 = 2, 3, 4, 6, ell0/xi = 1.45,
# H = 40.11 xi, W = 120.12 xi; torchfrac.analysis.fracture_energy on the run gives Gamma(v). docs/presets.md.
defaults:
  - figS4
  - _self_
geometry:
  H: 40.11
  W: 120.12
  seed_length: 10.0
  end_margin: 8.0
time:
  t_end: 300.0
output:
  interval: 0.5
