# @package _global_
# fig3b on 2 CPU cores (4 x 82k nodes; 1903 s run whole alone on the 2-core AMD EPYC VM on 2026-12-22): H = W = 60.27
# xi, treadmill, loads 1.4-2.6 as one batch, ell0/xi = 1.45. Lower loads than the paper's because the strip is 5x
# lower (see fig2_small). docs/presets.md. Measured (8855 s on one thread beside other work): all four straight
# over 4.7-5.3 H at 0.923-0.975 c_s (the same run whole alone), |tip_y| <= 6.3e-3 xi, no split even at 2.6 and no
# oscillation onset in 1200 tau.
defaults:
  - fig3b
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
