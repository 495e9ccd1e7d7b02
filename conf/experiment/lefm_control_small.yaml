# @package _global_
# lefm_control on 2 CPU cores: fig2_small's strip and load with the small-strain energy. Measured (69 min on one
# thread; 935 s run whole alone on the 2-core AMD EPYC VM on 2026-12-22, the same splits): straight at 0.92-0.93 c_s,
# then tip_split at 0.89 c_s at both loads (t = 1342 and 487 tau), no oscillation. docs/presets.md.
defaults:
  - fig2_small
  - override /material: linear
  - _self_
