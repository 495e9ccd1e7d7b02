# Treadmill (paper, Methods): the strip's window follows the tip, kept at tip_window * W; the far wake is
# dropped at the left and stretched intact material enters at the right (torchfrac/geometry/treadmill.py)
defaults:
  - strip
  - _self_
kind: treadmill
crack_tip: 0.5
tip_window: 0.5
