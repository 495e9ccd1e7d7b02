"""Analysis of run datasets (xarray in, xarray out): no solver imports, so it reads anyone's ``run.nc``.

- :func:`fracture_energy`: Gamma(v) from the J-integral of accelerating cracks, binned in v;
- :func:`steady_fracture_energy`: Gamma(v_ss), what a crack at a steady speed with steady fields takes per unit
  advance;
- :func:`crack_budget`: where G0 goes per unit crack advance (the crack's take, the fields' growth, the ends);
- :func:`oscillations`: onset, amplitude and wavelength of the path oscillations y(x), per sample and per member
  (onset path length, time and speed v_c, saturated amplitude and wavelength with their spread);
- :func:`regime`: per member arrested, straight, oscillating, tip_split or diverged, and where it was decided;
- :func:`ensemble`: per group of members differing only in one key (the noise seed), how often each regime
  occurs (with a Wilson interval) and where it was decided;
- :func:`analyse_run`: the run's Dataset with the variables of both added, ready to be written to NetCDF;
- :func:`analyse_until`: the same on the run's samples up to a time only (runs of different lengths on one window);
- :func:`band_profile`, :func:`snapshot_profiles`: the broken band behind the tip (its width, and how far side
  branches reach off the path) by distance behind the tip, from a phi field or a run's snapshots;
- :func:`band_energy`, :func:`widening`: the same from the series (a treadmill window's surface energy per unit
  crack length), and when it rose;
- :func:`opening_profile`, :func:`snapshot_openings`: the crack's opening behind the tip from a uy field or a
  run's snapshots, its largest value, where, and its ratio to the relaxed halves' opening eps_yy H.
"""

from torchfrac.analysis.ensemble import ensemble
from torchfrac.analysis.fracture_energy import crack_budget, fracture_energy, steady_fracture_energy
from torchfrac.analysis.oscillations import oscillations
from torchfrac.analysis.regime import REGIMES, analyse_run, analyse_until, regime
from torchfrac.analysis.wake import (
    band_energy,
    band_profile,
    opening_profile,
    snapshot_openings,
    snapshot_profiles,
    widening,
)

__all__ = ["REGIMES", "analyse_run", "analyse_until", "band_energy", "band_profile", "crack_budget", "ensemble",
           "fracture_energy", "opening_profile", "oscillations", "regime", "snapshot_openings", "snapshot_profiles",
           "steady_fracture_energy", "widening"]
