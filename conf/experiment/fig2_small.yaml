# @package _global_
# fig2 on 2 CPU cores (about 50 min at the measured 2.8e7 node-updates/s of a treadmill on the 2-core Xeon):
# H = 60.27 xi, W = 150.15 xi (205k nodes), treadmill, ell0/xi = 0.29, quenched noise. At the paper's H the
# load G0/Gamma0 = 2.6 means eps_yy = 3.6 %; at H = 60 it would be 7.7 %, far more energy per area near the tip,
# and small strips at large loads tip-split (issue 13: H = 40, G0/Gamma0 = 2.6 split at d ~ 100 xi). G0/Gamma0 =
# 1.8 (the load of the paper's Fig. S2, eps_yy 6.8 % here) instead. Measured (docs/numerics.md, "Regimes in
# small strips"): the crack runs straight at a steady 0.93 c_s, the paper's v_c, through 3 H (762 tau); the
# noise-seeded path perturbation grows too slowly (e per 120 xi) to reach an oscillation within this run.
# What it shows and what it cannot: README, "Presets".
defaults:
  - fig2
  - _self_
geometry:
  H: 60.27
  W: 150.15
  end_margin: 15.0
load:
  G0_over_Gamma0: 1.8
time:
  t_end: 2000.0
output:
  interval: 1.0
  snapshot_interval: 200.0
