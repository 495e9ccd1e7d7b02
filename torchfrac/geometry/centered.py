"""The centred crack (``geometry=centered``, the paper's Fig. S3): a seed crack in the middle of the strip.

The seed lies on y = 0 from ``W/2 - a_0/2`` to ``W/2 + a_0/2`` (``a_0 = seed_length``, xi) and grows
at both tips. The right tip is the run's ``tip_x``/``tip_y``; the left tip is tracked too
(``left_tip_x``), and the crack length is ``a = tip_x - left_tip_x`` (tip to tip). With the load
``G_0`` of a long strip, a short centred crack (``a << H``) feels a smaller energy release rate that
grows with ``a``: the crack accelerates, which is the geometry the paper uses for Gamma(v).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torchfrac.geometry.strip import segment_phi
from torchfrac.grid import Grid


@dataclass(frozen=True)
class Centered:
    """Centred seed crack of length ``seed_length`` (xi); two tips; ``reached_end`` when either tip is
    within ``end_margin`` (xi) of its end of the strip."""

    seed_length: float = 10.0
    end_margin: float = 6.0
    kind = "centered"
    two_tips = True
    moving_window = False

    def seed_tip(self, grid: Grid) -> float:
        """x (xi) of the seed's right tip."""
        return 0.5 * (grid.W + self.seed_length)

    def seed_phi(self, grid: Grid) -> np.ndarray:
        """Noise-free initial phi ``[ny, nx]``."""
        c = 0.5 * grid.W
        return segment_phi(grid, c - 0.5 * self.seed_length, c + 0.5 * self.seed_length)
