# @package _global_
# f_one on 2 CPU cores: fig2_small's strip and load with f(phi) = 1, which tip-splits early (measured at
# H = 20.37: G0/Gamma0 = 2.5 split at 0.65 c_s, d = 19 xi), so 600 tau suffice. README, "Presets".
defaults:
  - fig2_small
  - override /material: constant_mass
  - _self_
time:
  t_end: 600.0
