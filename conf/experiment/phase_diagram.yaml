# @package _global_
# Regime map: straight / oscillating / tip_split against G0/Gamma0 and ell0/xi (one batch of 12 members) for
# several H (a sweep: torchfrac-run -m experiment=phase_diagram); `torchfrac phase-diagram` draws the map.
# Treadmill, Delta = 0.21, beta = 0.28, quenched noise. 12 x 0.7e6 .. 2.0e6 nodes per job: GPU jobs.
defaults:
  - override /geometry: treadmill
  - override /noise: quenched
geometry:
  H: 106.05
  W: 150.15
  tip_window: 0.5
  end_margin: 15.0
load:
  G0_over_Gamma0: [1.4, 1.8, 2.2, 2.6, 3.0, 4.0]
material:
  ell0_over_xi: [0.29, 1.45]
time:
  t_end: 2000.0
output:
  interval: 1.0
hydra:
  sweeper:
    params:
      geometry.H: 106.05,200.13,300.09
