# @package _global_
# The paper's linear-elastic control: Fig. 2's strip and load with the small-strain energy (material=linear):
# straight cracks that tip-split above about 0.9 c_s, no oscillation. 6.1e6 nodes: a GPU job.
defaults:
  - fig2
  - override /material: linear
  - _self_
