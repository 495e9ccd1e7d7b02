# @package _global_
# fig4a on 2 CPU cores (about 55 min by the estimate, 5 x 82k nodes): H = W = 60.27 xi, treadmill, ell0/xi = 0.15-2.9 as one
# batch at G0/Gamma0 = 1.8. lambda needs several wavelengths inside the run and a strip high enough not to
# set it (the paper: H = 300); README, "Presets".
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
