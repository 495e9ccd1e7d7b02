# @package _global_
# fig2_small on a finer grid, Delta = 0.15 xi instead of the paper's 0.21: treadmill H = 40.05, W = 100.2 xi (669 x
# 268 nodes), ell0/xi = 0.29, G0/Gamma0 = 2.2 (eps_yy 9.3 %), noise 5e-2 per node, relaxed start, 1000 tau at dt =
# 0.0025 without the breaking-rate limit (1766 s on one thread of the 2-core Xeon beside another run). The small
# preset whose crack oscillates: measured (docs/notes/small-strip-regimes.md, "Finer grid"), this run goes straight
# at 0.95-0.96 c_s and oscillates from t = 766 tau, d = 201 +- 8 xi, v_c = 0.97 c_s, lambda_sat = 15.7 +- 1.0 xi, A
# still growing at 1000 tau (crests 0.4-0.55 xi); at dt/4 the same path to 0.02 xi, onset, lambda and A to 3 %. At dt
# = 0.005 with the limit (0.9 of this grid's phi limit, energy identity off by 10 %, 3 times this run's 3.5 %: hence
# dt/2 here) noise seeds 0, 1, 2 all oscillate the same way (onset d = 192-209 xi, lambda 15.5-17.4 xi). On the
# paper's grid the same crack splits in 3 of 3 seeds with today's code (fig2_small): the regime moves with the grid.
# At H = 60.15 on this grid 2.2 tip-splits (d = 245 xi) without oscillating. On a third grid, Delta = 0.105 xi (dt =
# 0.00175), the same crack tip-splits at d = 189 xi without oscillating: the oscillation is this grid's, not converged
# (docs/notes/third-grid.md). What it shows: docs/presets.md.
defaults:
  - fig2_small
  - _self_
grid:
  dx: 0.15
geometry:
  H: 40.05
  W: 100.2
load:
  G0_over_Gamma0: 2.2
time:
  dt: 0.0025
  phi_keep: 0.0
  t_end: 1000.0
