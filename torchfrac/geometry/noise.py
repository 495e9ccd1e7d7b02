"""Quenched noise of the initial phi: a property of the material, not of the run.

``phi -> phi (1 - A r)`` with ``r`` uniform in [0, 1) drawn from a counter-based hash (splitmix64) of
(member seed, material column, row). The value at a material node does not depend on the grid window,
the device, the batch or the order in which columns are made, so a treadmill's entering columns carry
the same disorder as the same material in a long plain strip, and runs are reproducible everywhere.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def uniform(seed: int, columns: np.ndarray, ny: int) -> np.ndarray:
    """``[ny, len(columns)]`` uniform numbers in [0, 1) for material columns ``columns`` (int) and rows 0..ny-1."""
    cols = np.asarray(columns, dtype=np.int64).astype(np.uint64)
    rows = np.arange(ny, dtype=np.uint64)
    key = _splitmix64(np.full((), seed, dtype=np.uint64) ^ np.uint64(0x5851F42D4C957F2D))
    with np.errstate(over="ignore"):
        node = (cols[None, :] << np.uint64(24)) ^ rows[:, None]
    z = _splitmix64(_splitmix64(key ^ node))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 2.0**53)


def apply_noise(phi: np.ndarray, amplitude: float, seed: int, first_column: int = 0) -> np.ndarray:
    """``phi (1 - A r)`` for a block ``[ny, n]`` of material columns starting at ``first_column``."""
    if amplitude <= 0:
        return phi
    ny, n = phi.shape
    r = uniform(seed, np.arange(first_column, first_column + n), ny)
    return phi * (1.0 - amplitude * r)
