# @package _global_
# The regime map of the small strips on fig2_small_fine's finer grid (Delta = 0.15 xi, dt = 0.0025 without the
# breaking-rate limit, noise 5e-2 per node, relaxed start): G0/Gamma0 = 2.0, 2.2, 2.6 at ell0/xi = 0.29 (one batch
# of 3) for H = 20.1 and 30.15 xi (torchfrac-run -m experiment=phase_diagram_small_fine; without -m the H = 30.15
# job), W = 100.2 xi, 1000 tau. The map's third panel, H = 40.05 (fig2_small_fine's strip, 20 min on both cores),
# is run apart. Over the hour on 2 cores: on the 2-core Xeon (7.1e7 cell-updates/s) the H = 30.15 job
# (3 x 135k nodes, 400k steps) took about 38 min and the H = 20.1 job 25 min; on the 2-core AMD EPYC VM of
# 2026-12-21, run whole, 26 + 86 min under heavy host load (42 min for the H = 30.15 batch that morning).
# Run whole with the code of 2026-12-21 (docs/notes/border-case-h30.md): straight at 2.0 (paths
# wander 0.48 and 0.22 xi); at 2.2 H = 20 oscillates (onset d = 132 xi, v_c 0.99 c_s, lambda 17 +- 5 xi,
# irregular) and H = 30 tip-splits (d = 225 xi, 0.94 c_s; it oscillated with the earlier code: a border case);
# tip_split at 2.6 (d = 67 xi). Earlier, member by member on one thread, H = 20 at 2.2 diverged at 963 tau; the
# onsets, splits and the H = 30 straight crack were the same at dt/4. H = 20.1 is an even number of cells (the
# run warns). Not converged in Delta:
# on Delta = 0.105 xi the H = 20 crack at 2.2 tip-splits at d = 119 xi (docs/notes/third-grid.md), on 0.21
# and 0.15 it oscillates from d = 155 and 138 xi; there the band lies lower: 2.0 straight, 2.1 oscillating (onset
# d = 193 xi, lambda 11.8 xi), 2.2 tip_split. What it shows: docs/presets.md.
defaults:
  - fig2_small_fine
  - _self_
geometry:
  H: 30.15
load:
  G0_over_Gamma0: [2.0, 2.2, 2.6]
hydra:
  sweeper:
    params:
      geometry.H: 20.1,30.15
