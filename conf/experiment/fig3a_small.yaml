# @package _global_
# fig3a on 2 CPU cores (about 45 min, 4 x 82k nodes): H = W = 60.27 xi, treadmill, loads 1.4-2.6 as one batch,
# ell0/xi = 0.29. Lower loads than the paper's because the strip is 5x lower (see fig2_small). README, "Presets".
defaults:
  - fig3a
  - _self_
geometry:
  H: 60.27
  W: 60.27
  end_margin: 8.0
load:
  G0_over_Gamma0: [1.4, 1.8, 2.2, 2.6]
time:
  t_end: 1200.0
output:
  interval: 1.0
