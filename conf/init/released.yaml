# The uniformly stretched strip with the seed crack (no relaxation): strong waves from the crack faces
defaults:
  - preload
  - _self_
start: released
