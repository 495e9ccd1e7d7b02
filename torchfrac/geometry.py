"""Strip geometry, loading and the initial state.

- Strip ``[0, W] x [-H/2, H/2]`` (xi). Top and bottom node rows are held at
  ``u = (0, +-delta_y)``; the left and right columns are rollers (``u_x = 0``,
  ``u_y`` free, no shear traction), so the uniformly stretched strip
  ``F = diag(1, 1 + eps_yy)`` is an exact discrete equilibrium. phi has the
  natural (zero-flux) condition on every edge.
- Load: ``G_0 = mu W(eps_yy) H`` with ``Gamma_0 = ell_0 mu``, so
  ``W(eps_yy) = (G_0/Gamma_0) (ell_0/xi) / (H/xi)``.
- Seed crack along y = 0 from the left edge to ``x_tip``: ``phi = Phi(r)``
  with r the distance to the segment and ``Phi`` the 1D equilibrium profile
  ``Phi' = sqrt(1 - g(Phi))``, ``Phi(0) = 0``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import torch

from torchfrac.grid import Grid
from torchfrac.materials import uniaxial_energy


def _profile_slope(p: np.ndarray) -> np.ndarray:
    g = 4 * p**3 - 3 * p**4
    return np.sqrt(np.clip(1.0 - g, 0.0, None))


def fracture_energy_integral() -> float:
    """``I = int_0^1 sqrt(1 - g(phi)) dphi`` (Gamma_0 = 4 I e_c xi)."""
    x, w = np.polynomial.legendre.leggauss(64)
    p = 0.5 * (x + 1.0)
    return float(0.5 * np.sum(w * _profile_slope(p)))


I_GAMMA = fracture_energy_integral()
GAMMA0_OVER_ECXI = 4.0 * I_GAMMA  # 2.8663


def ec_over_mu(ell0_over_xi: float) -> float:
    """e_c/mu from ell_0/xi = Gamma_0/(mu xi) = 4 I e_c/mu."""
    return ell0_over_xi / GAMMA0_OVER_ECXI


def background_strain(G0_over_Gamma0: float, ell0_over_xi: float, H: float, elasticity: str = "neo_hookean", j_min: float = 0.2) -> float:
    """eps_yy of the intact strip storing ``G_0 = mu W(eps_yy) H`` per unit length."""
    target = G0_over_Gamma0 * ell0_over_xi / H
    lo, hi = 0.0, 1.0
    while uniaxial_energy(hi, elasticity, j_min) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if uniaxial_energy(mid, elasticity, j_min) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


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


def seed_crack_phi(grid: Grid, tip_x: float) -> np.ndarray:
    """phi ``[ny, nx]`` of a straight seed crack on y = 0 from x = 0 to ``tip_x``."""
    x = np.arange(grid.nx) * grid.dx
    y = (np.arange(grid.ny) - (grid.ny - 1) / 2) * grid.dx
    X, Y = np.meshgrid(x, y)
    r = np.where(X <= tip_x, np.abs(Y), np.hypot(X - tip_x, Y))
    return crack_profile(r)


def free_mask(grid: Grid, dtype: torch.dtype, device) -> torch.Tensor:
    """``[1, 2, ny, nx]``: 1 on free DOF; top/bottom rows held, left/right columns ``u_x`` held."""
    m = torch.ones(1, 2, grid.ny, grid.nx, dtype=dtype, device=device)
    m[:, :, 0, :] = 0
    m[:, :, -1, :] = 0
    m[:, 0, :, 0] = 0
    m[:, 0, :, -1] = 0
    return m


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
            raise ValueError(f"{key}={val!r} must be a positive number (xi)")
    cells = {}
    for key, L in (("geometry.H", H), ("geometry.W", W)):
        n = L / dx
        k = round(n)
        if abs(n - k) > 1e-6 * max(1.0, n):
            lo, hi = math.floor(n), math.ceil(n)
            raise ValueError(
                f"{key}={L} is {n:.4f} cells of grid.dx={dx}: not a whole number of cells; "
                f"use {key}={lo * dx:.6g} ({lo} cells) or {hi * dx:.6g} ({hi} cells)"
            )
        if k < min_cells:
            raise ValueError(f"{key}={L} gives {k} cells of grid.dx={dx}; at least {min_cells} cells are needed")
        cells[key] = k
    return Grid(nx=cells["geometry.W"] + 1, ny=cells["geometry.H"] + 1, dx=float(dx))
