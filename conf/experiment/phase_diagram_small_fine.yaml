# @package _global_
# The regime map of the small strips on fig2_small_fine's finer grid (Delta = 0.15 xi, dt = 0.0025 without the
# breaking-rate limit, noise 5e-2 per node, relaxed start): G0/Gamma0 = 2.0, 2.2, 2.6 at ell0/xi = 0.29 (one batch
# of 3) for H = 20.1 and 30.15 xi (torchfrac-run -m experiment=phase_diagram_small_fine; without -m the H = 30.15
# job), W = 100.2 xi, 1000 tau. The map's third panel, H = 40.05 (fig2_small_fine's strip, 50 min on both cores),
# is run apart. On both cores of the 2-core Xeon (7.1e7 cell-updates/s, measured on the H = 30.15 job) that job
# (3 x 135k nodes, 400k steps) takes about 38 min and the H = 20.1 job 25 min, the sweep about 63 min.
# Measured member by member on one thread (a batch member is bitwise the run alone; docs/numerics.md, "The finer
# grid's regime map"): straight at 2.0 (at H = 20 only by the analysis: its path wanders up to 0.9 xi);
# oscillating at 2.2 (H = 20: onset d = 132 xi, lambda 12 xi, the member diverges at 963 tau; H = 30: onset
# d = 194 xi, lambda 14.7 xi by 1000 tau); tip_split at 2.6 (d = 67 xi). The onsets, splits and the H = 30
# straight crack are the same at dt/4. H = 20.1 is an even number of cells (the run warns). Not converged in Delta:
# on Delta = 0.105 xi the H = 20 crack at 2.2 tip-splits at d = 119 xi (docs/numerics.md, "A third grid"), on 0.21
# and 0.15 it oscillates from d = 155 and 138 xi; there the band lies lower: 2.0 straight, 2.1 oscillating (onset
# d = 193 xi, lambda 11.8 xi), 2.2 tip_split. What it shows: README.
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
