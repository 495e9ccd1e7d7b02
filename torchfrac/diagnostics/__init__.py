"""Diagnostics: functions that read a State (or its fields) and never change it.

- :mod:`.tip`: the crack tip (phi = 1/2 contour, sub-grid);
- :mod:`.energies`: per-member energies, finiteness and the energy identity's error.

Torch only (no xarray, no I/O), so they run on any device at output intervals.
"""

from torchfrac.diagnostics.energies import energies, energy_balance, energy_error, finite_members
from torchfrac.diagnostics.tip import row_crossings, tip_position

__all__ = ["energies", "energy_balance", "energy_error", "finite_members", "row_crossings", "tip_position"]
