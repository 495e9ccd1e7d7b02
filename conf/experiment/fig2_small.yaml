# @package _global_
# fig2 on 2 CPU cores (2 x 92k nodes, 1800 tau; 959 s run whole alone on the 2-core AMD EPYC VM on 2026-12-22):
# treadmill H = 40.11 xi, W = 100.17 xi, ell0/xi = 0.29, G0/Gamma0 = 1.8 and 2.2 as one batch, quenched noise of
# amplitude 0.05 (50x the default: in a strip this small the noise-seeded path perturbation grows slowly and needs a
# larger seed), the u-only relaxed start of the measured run. At the paper's load 2.6 a strip this low tip-splits
# (H = 40: d ~ 100 xi). Measured with the current code (docs/notes/small-strip-regimes.md, "Seed 0 rerun whole"):
# 1.8 runs straight at 0.946 c_s (|y| <= 2e-3 xi); 2.2 runs straight at 0.96 c_s, then tip-splits at t = 1252 tau (d =
# 330 xi, 0.90 c_s) without oscillating, as noise seeds 1 and 2 do (1262 and 1255 tau). It sits on the border between
# oscillating and splitting: with the code of 2026-12-17 seed 0 left the line at 1156 tau and oscillated
# irregularly (A_sat = 0.46 +- 0.19 xi, lambda_sat = 23 +- 17 xi), and path perturbations of 0.01-0.02 xi decide
# (docs/notes/small-strip-regimes.md, "Numerics check of the onset itself", "Seed ensemble"). On the finer grid of
# fig2_small_fine the same crack oscillates in every seed tried. The strong noise relaxes ahead of the tip (0.14
# Gamma_0 per unit advance); as in every steady crack of these strips the broken band widens again 10-15 xi behind the
# tip, about 0.5 Gamma_0 more fracture energy (docs/notes/energy-budget-small-treadmills.md). What it shows: docs/presets.md.
defaults:
  - fig2
  - override /init: relaxed
  - _self_
geometry:
  H: 40.11
  W: 100.17
  end_margin: 10.0
load:
  G0_over_Gamma0: [1.8, 2.2]
noise:
  amplitude: 0.05
time:
  t_end: 1800.0
output:
  interval: 1.0
  snapshot_interval: 100.0
