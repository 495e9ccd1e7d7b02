# @package _global_
# fig4a on 2 CPU cores (5 x 82k nodes; run whole alone on the 2-core AMD EPYC VM on 2026-12-21 in 1454 s): H = W =
# 60.27 xi, treadmill, ell0/xi = 0.15-2.9 as one batch at G0/Gamma0 = 1.8. lambda needs several wavelengths inside
# the run and a strip high enough not to set it (the paper: H = 300); docs/presets.md. Measured (5823 s on one
# thread beside another run): all five straight over 4.5 H at 0.929-0.963 c_s, v rising with ell0/xi; no oscillation
# onset in 1100 tau, so no lambda.
defaults:
  - fig4a
  - _self_
geometry:
  H: 60.27
  W: 60.27
  end_margin: 8.0
load:
  G0_over_Gamma0: 1.8
time:
  t_end: 1100.0
output:
  interval: 1.0
