"""Stability limits of the explicit scheme, computed for the actual model.

- Elastic (velocity Verlet): ``dt < 2 / omega_max`` with ``omega_max^2`` the
  largest eigenvalue of ``beta^2 M^-1 K``, K the tangent stiffness of the
  stretched intact strip. Found by power iteration on a small patch.
- compressed: the same for cells squeezed uniaxially down to the guard,
  where the neo-Hookean tangent is largest (binding only for a small J_guard).
- phi (explicit midpoint, stable on the real interval [-2, 0] like Euler):
  ``dt < 2 / (8/dx^2 + 6)``: 8/dx^2 is the largest eigenvalue of the
  5-point Laplacian and 6 = max |g''(1)|/2 the relaxation rate of intact phi.
"""

from __future__ import annotations

from functools import lru_cache

import torch

from torchfrac.errors import ConfigError
from torchfrac.grid import Grid
from torchfrac.model import cell_weights, elastic_force, make_model, nodal_mass


def phi_dt_limit(dx: float) -> float:
    """Largest stable dt (tau) of the explicit phi update at grid spacing dx."""
    return 2.0 / (8.0 / dx**2 + 6.0)


@lru_cache(maxsize=256)
def elastic_dt_limit(dx: float, beta: float, eps: float, elasticity: str, mass: str, j_min: float = 0.2, j_guard: float = 0.1,
                     n: int = 24, iters: int = 300) -> float:
    """Largest stable dt (tau) of the u update for a strip stretched by eps (float64, CPU)."""
    grid = Grid(nx=n, ny=n, dx=dx)
    model = make_model(grid, [0.1], [beta], elasticity=elasticity, mass=mass, j_min=j_min, j_guard=j_guard)
    phi = torch.ones(1, 1, n, n, dtype=torch.float64)
    _, g_c, _ = cell_weights(model, phi)
    M = nodal_mass(model, g_c)
    y = (torch.arange(n, dtype=torch.float64) - (n - 1) / 2) * dx
    u0 = torch.zeros(1, 2, n, n, dtype=torch.float64)
    u0[:, 1] = eps * y.view(-1, 1)
    gen = torch.Generator().manual_seed(1)
    v = torch.randn(1, 2, n, n, dtype=torch.float64, generator=gen)
    h = 1e-6
    lam = torch.zeros(())
    for _ in range(iters):
        v = v / v.norm()
        kv = -(elastic_force(model, u0 + h * v, g_c)[0] - elastic_force(model, u0 - h * v, g_c)[0]) / (2 * h)
        w = kv / M
        lam = (v * w).sum()
        v = w
    omega = (beta**2 * float(lam)) ** 0.5
    return 2.0 / omega


def compressed_dt_limit(dx: float, beta: float, elasticity: str, mass: str, j_min: float = 0.2,
                        j_guard: float = 0.1) -> float:
    """Smallest elastic limit (tau) over cells squeezed uniaxially to det F in [J_guard/2, 1].

    The neo-Hookean tangent grows as det F falls; the guard caps it below J_guard.
    """
    if elasticity != "neo_hookean":
        return elastic_dt_limit(dx, beta, 0.0, elasticity, mass, j_min, j_guard, n=16, iters=150)
    dets = sorted({max(0.5 * j_guard, 0.01), j_guard, 0.5 * (j_guard + j_min), j_min, 1.5 * j_min, 0.5, 1.0})
    return min(elastic_dt_limit(dx, beta, d - 1.0, elasticity, mass, j_min, j_guard, n=16, iters=150)
               for d in dets if d > 0)


def dt_limits(dx: float, betas, eps_list, elasticity: str, mass: str, j_min: float = 0.2,
              j_guard: float = 0.1) -> dict[str, float]:
    """All limits (tau): elastic (stretched intact strip), compressed (worst squeezed cell), phi."""
    el = min(elastic_dt_limit(dx, float(b), float(e), elasticity, mass, j_min, j_guard) for b, e in zip(betas, eps_list))
    comp = min(compressed_dt_limit(dx, float(b), elasticity, mass, j_min, j_guard) for b in set(map(float, betas)))
    return {"elastic": el, "compressed": comp, "phi": phi_dt_limit(dx)}


def check_dt(dt: float, limits: dict[str, float]) -> None:
    """Refuse a dt above either stability limit with a message naming the limit."""
    for name, lim in limits.items():
        if dt > lim:
            raise ConfigError(
                f"time.dt={dt} tau is above the {name} stability limit {lim:.4g} tau of this scheme "
                f"(limits: " + ", ".join(f"{k} {v:.4g}" for k, v in limits.items()) + "); choose a smaller time.dt"
            )
