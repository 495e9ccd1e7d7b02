"""The strip: grid, boundary conditions, stretched state, and the edge-crack geometry.

- Strip ``[0, W] x [-H/2, H/2]`` (xi). Top and bottom node rows are held at
  ``u = (0, +-delta_y)``; the left and right columns are rollers (``u_x = 0``,
  ``u_y`` free, no shear traction), so the uniformly stretched strip
  ``F = diag(1, 1 + eps_yy)`` is an exact discrete equilibrium. phi has the
  natural (zero-flux) condition on every edge. Every geometry uses them.
- Seed cracks lie on y = 0: ``phi = Phi(r)`` with r the distance to the seed
  segment and ``Phi`` the 1D equilibrium profile (:mod:`.profile`).
- :class:`Strip` (``geometry=strip``): an edge crack from the left edge to
  ``x = crack_tip W``, running right through a fixed strip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from torchfrac.errors import ConfigError
from torchfrac.geometry.profile import crack_profile
from torchfrac.grid import Grid
from torchfrac.relax import strip_free


def segment_phi(grid: Grid, x0: float, x1: float) -> np.ndarray:
    """phi ``[ny, nx]`` of a straight seed crack on y = 0 from ``x0`` to ``x1`` (xi; ``x0 <= x1``)."""
    x = np.arange(grid.nx) * grid.dx
    y = (np.arange(grid.ny) - (grid.ny - 1) / 2) * grid.dx
    X, Y = np.meshgrid(x, y)
    dxs = np.where(X < x0, x0 - X, np.where(X > x1, X - x1, 0.0))
    return crack_profile(np.hypot(dxs, Y))


def seed_crack_phi(grid: Grid, tip_x: float) -> np.ndarray:
    """phi ``[ny, nx]`` of a straight seed crack on y = 0 from the left edge (and beyond) to ``tip_x``."""
    return segment_phi(grid, -math.inf, tip_x)


def free_mask(grid: Grid, dtype: torch.dtype, device, hold_right: bool = False) -> torch.Tensor:
    """``[1, 2, ny, nx]``: 1 on free DOF; top/bottom rows held, left/right columns ``u_x`` held (rollers);
    with ``hold_right`` the right column's ``u_y`` too (a treadmill's grip at the background state)."""
    return strip_free(grid.nx, grid.ny, torch.empty((), dtype=dtype, device=device), hold_right)


def stretched_u(grid: Grid, eps: torch.Tensor) -> torch.Tensor:
    """Uniform stretch ``u = (0, eps y)`` for each member, ``[B, 2, ny, nx]``; eps ``[B]``."""
    _, y = grid.coords(dtype=eps.dtype, device=eps.device)
    B = eps.shape[0]
    u = torch.zeros(B, 2, grid.ny, grid.nx, dtype=eps.dtype, device=eps.device)
    u[:, 1] = eps.view(B, 1, 1) * y.view(1, -1, 1)
    return u


def grid_from_lengths(H: float, W: float, dx: float, min_cells: int = 8) -> Grid:
    """Grid of a strip, refusing lengths that are not whole numbers of cells."""
    for key, val in (("geometry.H", H), ("geometry.W", W), ("grid.dx", dx)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ConfigError(f"{key}={val!r} must be a positive number (xi)")
    cells = {}
    for key, L in (("geometry.H", H), ("geometry.W", W)):
        n = L / dx
        k = round(n)
        if abs(n - k) > 1e-6 * max(1.0, n):
            lo, hi = math.floor(n), math.ceil(n)
            raise ConfigError(
                f"{key}={L} is {n:.4f} cells of grid.dx={dx}: not a whole number of cells; "
                f"use {key}={lo * dx:.6g} ({lo} cells) or {hi * dx:.6g} ({hi} cells)"
            )
        if k < min_cells:
            raise ConfigError(f"{key}={L} gives {k} cells of grid.dx={dx}; at least {min_cells} cells are needed")
        cells[key] = k
    return Grid(nx=cells["geometry.W"] + 1, ny=cells["geometry.H"] + 1, dx=float(dx))


@dataclass(frozen=True)
class Strip:
    """Edge crack from the left edge to ``x = crack_tip W`` in a fixed strip; one tip, running right.

    A tip within ``end_margin`` (xi) of the right edge has ``reached_end``.
    """

    crack_tip: float = 0.3
    end_margin: float = 6.0
    kind = "strip"
    two_tips = False
    moving_window = False

    def seed_tip(self, grid: Grid) -> float:
        """x (xi) of the seed's right tip."""
        return self.crack_tip * grid.W

    def seed_phi(self, grid: Grid) -> np.ndarray:
        """Noise-free initial phi ``[ny, nx]``."""
        return seed_crack_phi(grid, self.seed_tip(grid))
