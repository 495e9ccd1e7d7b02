# @package _global_
# The older phase-field model f(phi) = 1 (material=constant_mass, Methods): tip-splitting at 0.40-0.55 c_s.
# Fig. 2's strip and load. 6.1e6 nodes: a GPU job.
defaults:
  - fig2
  - override /material: constant_mass
  - _self_
