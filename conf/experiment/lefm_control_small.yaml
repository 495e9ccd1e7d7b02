# @package _global_
# lefm_control on 2 CPU cores: fig2_small's strip and load with the small-strain energy. README, "Presets".
defaults:
  - fig2_small
  - override /material: linear
  - _self_
