# @package _global_
# fig3a on 2 CPU cores (4 x 82k nodes; 1877 s run whole alone on the 2-core AMD EPYC VM on 2026-12-22): H = W = 60.27
# xi, treadmill, loads 1.4-2.6 as one batch, ell0/xi = 0.29. Lower loads than the paper's because the strip is 5x
# lower (see fig2_small). Measured: 1.4, 1.8, 2.2 straight at 0.91, 0.93, 0.95 c_s; 2.6 tip_split at t = 736 tau
# (0.87 c_s). docs/presets.md.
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
