# u relaxed to static equilibrium at the load with the seed phi held (the tip's phi then collapses within
# the first 0.3 tau: a supersonic first sample; docs/numerics.md)
defaults:
  - preload
  - _self_
start: relaxed
