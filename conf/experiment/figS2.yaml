# @package _global_
# Paper Fig. S2 (system-size independence of lambda): H/ell0 = 365, 730, 1030, 1460 at ell0/xi = 0.29, i.e.
# H = 106.05 .. 423.57 xi (odd numbers of cells), W = 1030 ell0 = 298.7 xi, G0/Gamma0 = 1.8, Delta = 0.21,
# beta = 0.28, treadmill. The heights change the grid, so they are a sweep: torchfrac-run -m experiment=figS2
# (one job per H). 0.7e6 .. 2.9e6 nodes: GPU jobs.
defaults:
  - override /geometry: treadmill
  - override /noise: quenched
geometry:
  H: 106.05
  W: 298.83
  tip_window: 0.5
  end_margin: 20.0
load:
  G0_over_Gamma0: 1.8
material:
  ell0_over_xi: 0.29
time:
  # 6000, not 4000: at H = 106.05 xi the path starts to oscillate only at t ~ 3800 tau (d ~ 950 xi = 9 H;
  # docs/reproducing.md), so a run to 4000 ends at the onset
  # the band's widening before it comes at d ~ 6 H, so the larger strips need longer: the full-size campaign
  # runs H = 211.89 xi to 10000 (FIGS2_H212_T_END in scripts/studies/reproduce.py)
  t_end: 6000.0
output:
  interval: 2.0
hydra:
  sweeper:
    params:
      geometry.H: 106.05,211.89,298.83,423.57
