# The older model: f(phi) = 1 (tip-splits at 0.4-0.55 c_s)
defaults:
  - neo_hookean
  - _self_
mass: constant
