"""The 1D equilibrium crack profile ``Phi(r)``: ``Phi' = sqrt(1 - g(Phi))``, ``Phi(0) = 0`` (r in xi).

Its energy is Gamma_0 = 4 I e_c xi; seed cracks are ``phi = Phi(distance to the seed segment)``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


def profile_distance(phi: np.ndarray) -> np.ndarray:
    """Distance r(Phi) from the crack line of the 1D profile, in closed form (xi).

    ``1 - g(p) = (1 - p)^2 (3 p^2 + 2 p + 1)``, so with ``q = 1 - p``
    ``r(Phi) = int_0^Phi dp / sqrt(1 - g) = G(1) - G(1 - Phi)``,
    ``G(q) = -ln((12 - 8 q + 2 sqrt(6) sqrt(3 q^2 - 8 q + 6)) / q) / sqrt(6)``.
    """
    s6 = math.sqrt(6.0)

    def G(q):
        return -np.log((12.0 - 8.0 * q + 2.0 * s6 * np.sqrt(3.0 * q * q - 8.0 * q + 6.0)) / q) / s6

    return G(1.0) - G(1.0 - np.asarray(phi, dtype=np.float64))


@lru_cache(maxsize=1)
def _profile_table(r_max: float = 12.0, n: int = 24001) -> tuple[np.ndarray, np.ndarray]:
    """Phi on ``n`` points of [0, r_max]: the closed-form r(Phi) inverted by interpolation in 1 - Phi."""
    q = np.unique(np.concatenate([np.geomspace(1e-15, 1.0, 100001), np.linspace(0.0, 1.0, 20001)[1:]]))
    r = profile_distance(1.0 - q)
    rr = np.linspace(0.0, r_max, n)
    return rr, 1.0 - np.interp(rr, r[::-1], q[::-1])


def crack_profile(r: np.ndarray) -> np.ndarray:
    """1D equilibrium crack profile Phi(|r|) (r in xi), interpolated from the table; 1 beyond it."""
    rr, tab = _profile_table()
    return np.interp(np.abs(r), rr, tab, right=1.0)
