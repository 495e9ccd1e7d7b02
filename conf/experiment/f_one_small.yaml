# @package _global_
# f_one on 2 CPU cores: fig2_small's strip and load with f(phi) = 1, which tip-splits early, so 600 tau suffice
# (measured, 22 min on one thread: G0/Gamma0 = 1.8 split at 0.51 c_s, d = 31 xi; 2.2 at 0.60 c_s, d = 20 xi;
# the paper's f = 1 model splits at 0.40-0.55 c_s). docs/presets.md.
defaults:
  - fig2_small
  - override /material: constant_mass
  - _self_
time:
  t_end: 600.0
