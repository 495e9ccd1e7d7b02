# @package _global_
# fig4a on fig2_small_fine's finer grid (Delta = 0.15 xi, treadmill H = 40.05, W = 100.2 xi, dt = 0.0025 without the
# breaking-rate limit, noise 5e-2 per node, relaxed start): ell0/xi = 0.15, 0.29, 0.58 as one batch at G0/Gamma0 =
# 2.2 (eps_yy 6.6, 9.3, 13.4 %), 1000 tau. 3 x 179k nodes, 400k steps: 73 min predicted alone on both cores of the
# 2-core AMD EPYC VM on 2026-12-21 (scripts/benchmarks/preset_costs.py), over the hour; fig4a_small is fig4a's hour-sized
# preset. At H = 30.15 (42 min) no member oscillates cleanly (docs/notes/border-case-h30.md). Measured
# member by member on one thread beside another run (a batch member is bitwise the run alone;
# docs/notes/fine-grid-fig4a.md), 1690-1890 s each: 0.15 oscillates from d = 162 xi (lambda_sat 13.5 +- 2.0 xi),
# 0.29 from d = 201 xi (15.7 +- 1.0 xi), 0.58 runs straight at 0.97 c_s (a steady sub-threshold path oscillation of
# 0.006 xi and 13.4 xi wavelength); ell0/xi = 0.22, run apart, tip-splits at d = 193 xi as its oscillation starts (not
# at dt/4). In this strip lambda is 12-16 xi whatever Gamma(v_c)/mu (0.19-0.76 xi), so it cannot show Fig. 4a's line;
# it shows the crack's regime changing with ell0/xi at one load. The oscillation at 0.29 is this grid's: on Delta =
# 0.105 xi the same crack tip-splits (docs/notes/third-grid.md). What it shows: docs/presets.md.
defaults:
  - fig2_small_fine
  - _self_
material:
  ell0_over_xi: [0.15, 0.29, 0.58]
