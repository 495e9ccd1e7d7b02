# @package _global_
# figS2 on 2 CPU cores: H = 40.11, 60.27, 80.01 xi (a sweep: torchfrac-run -m experiment=figS2_small), W = 100.17 xi,
# G0/Gamma0 = 1.8, ell0/xi = 0.29, treadmill; 1500 tau each, the sweep 25 min alone on 2 cores (the 183k-node job
# 12 min). Straight in all three (0.946, 0.937, 0.932 c_s). docs/presets.md.
defaults:
  - figS2
  - _self_
geometry:
  H: 40.11
  W: 100.17
  end_margin: 10.0
time:
  t_end: 1500.0
output:
  interval: 1.0
hydra:
  sweeper:
    params:
      geometry.H: 40.11,60.27,80.01
