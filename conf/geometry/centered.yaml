# Centred crack (paper, Fig. S3): a seed of seed_length xi in the middle of the strip, growing at both tips
defaults:
  - strip
  - _self_
kind: centered
seed_length: 10.0
