# Small-strain (linear elastic) control of the same energy
defaults:
  - neo_hookean
  - _self_
elasticity: linear
