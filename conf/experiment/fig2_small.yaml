# @package _global_
# fig2 on 2 CPU cores (about 45 min on the 2-core Xeon, 2 x 92k nodes, 1800 tau): treadmill H = 40.11 xi,
# W = 100.17 xi, ell0/xi = 0.29, G0/Gamma0 = 1.8 and 2.2 as one batch, quenched noise of amplitude 0.05 (50x the
# default: in a strip this small the noise-seeded path perturbation grows slowly and needs a larger seed), the
# u-only relaxed start of the measured run. At the paper's load 2.6 a strip this low tip-splits (H = 40: d ~ 100 xi).
# Measured (docs/numerics.md, "Regimes in small strips"): G0/Gamma0 = 2.2 runs straight at 0.96 c_s, then from
# t = 1156 tau (d = 305 xi) oscillates irregularly (A_sat = 0.46 +- 0.19 xi, lambda_sat = 23 +- 17 xi); 1.8 stays
# straight (0.94 c_s, |y| of 2e-3 xi). The strong noise relaxes ahead of the tip (0.14 Gamma_0 per unit advance);
# as in every steady crack of these strips the broken band widens again 10-15 xi behind the tip, about 0.5 Gamma_0
# more fracture energy (docs/numerics.md, "Energy budget ..."). Not robust: at dt/4 without the breaking-rate limit
# the 2.2 crack split at 1254 tau instead; path perturbations of 0.01-0.02 xi decide between oscillating and
# splitting here (docs/numerics.md, "Numerics check of the onset itself"), and with noise seeds 1 and 2 it splits
# at 1262 and 1255 tau (1 of 3 seeds oscillates: docs/numerics.md, "Seed ensemble"). What it shows: README.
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
