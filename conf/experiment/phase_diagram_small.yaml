# @package _global_
# phase_diagram on 2 CPU cores: G0/Gamma0 = 1.4, 1.8, 2.6, 3.5 x ell0/xi = 0.29, 1.45 (8 members) for H = 20.37 and
# 40.11 xi (torchfrac-run -m experiment=phase_diagram_small), W = 80.01 xi; the larger job (8 x 73k nodes,
# 600 tau) 96 min on one thread beside other runs; the whole sweep alone on both cores of the 2-core AMD EPYC VM
# on 2026-12-21 took 1008 s (6 + 10 min, no hypervisor steal), every regime as measured before. docs/presets.md.
defaults:
  - phase_diagram
  - _self_
geometry:
  H: 40.11
  W: 80.01
  end_margin: 8.0
load:
  G0_over_Gamma0: [1.4, 1.8, 2.6, 3.5]
time:
  t_end: 600.0
hydra:
  sweeper:
    params:
      geometry.H: 20.37,40.11
