# torchfrac default run: a small strip, a crack accelerating from rest.
defaults:
  - base_config
  - material: neo_hookean
  - load: default
  - geometry: strip
  - grid: paper
  - time: default
  - noise: none
  - init: preload
  - output: default
  - solver: default
  - diagnostics: default
  - optional experiment: null
  - _self_

device: auto
dtype: float32

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
