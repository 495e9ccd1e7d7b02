"""Stability limits of the explicit scheme, computed for the actual model.

- Elastic (velocity Verlet): ``dt < 2 / omega_max`` with ``omega_max^2`` the
  largest eigenvalue of ``beta^2 M^-1 K``, K the tangent stiffness of the
  stretched intact strip. Found by power iteration on a small patch.
- compressed: the same for cells squeezed uniaxially down to the guard,
  where the neo-Hookean tangent is largest (binding only for a small J_guard).
- wake (advisory, not enforced): cells squeezed to the same det F while
  stretched ``WAKE_STRETCH`` times across, as in the broken cells on the crack
  line behind a fast tip; the h(det F) tangent grows with |cof F|^2, so this
  limit is about the compressed one over the stretch.
- phi (explicit midpoint, stable on the real interval [-2, 0] like Euler):
  ``dt < 2 / (8/dx^2 + 6)``: 8/dx^2 is the largest eigenvalue of the
  5-point Laplacian and 6 = max |g''(1)|/2 the relaxation rate of intact phi.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from torchfrac.errors import ConfigError
from torchfrac.grid import Grid
from torchfrac.model import cell_weights, elastic_force, make_model, nodal_mass


def phi_dt_limit(dx: float) -> float:
    """Largest stable dt (tau) of the explicit phi update at grid spacing dx."""
    return 2.0 / (8.0 / dx**2 + 6.0)


WAKE_STRETCH = 2.0
"""Stretch across (lambda_y) of the squeezed cells of the wake limit. Measured (docs/notes/wake-limit-blowup.md;
docs/numerics.md, "The wake limit"): with J_min = 0.1 a steady crack blew up at dt = 0.005 from crack-line cells
3-6 xi behind the tip at det F 0.26, |F|^2 5.8; at this stretch the limit is 0.0031 tau there (dt = 0.0025 ran on),
and 0.0094 tau for the default J_min = 0.2 (dt = 0.01 spoilt members of the dt scan, 0.005 none)."""

_LIMITS: dict[tuple, float] = {}
"""Elastic limits computed so far, by (dx, beta, eps_y, eps_x, elasticity, mass, j_min, j_guard, n, iters)."""


def elastic_dt_limits(dx: float, cases: Sequence[tuple[float, ...]], elasticity: str, mass: str,
                      j_min: float = 0.2, j_guard: float = 0.1, n: int = 24, iters: int = 300) -> list[float]:
    """Largest stable dt (tau) of the u update for each ``(beta, eps_y)`` or ``(beta, eps_y, eps_x)`` case: an
    ``n x n`` patch stretched by eps_y across and eps_x along (float64, CPU), all new cases in one batched power
    iteration on one thread (a patch this small runs fastest, and is not slowed by a busy machine's thread
    pool), cached per case."""
    keys = [(float(dx), float(c[0]), float(c[1]), float(c[2]) if len(c) > 2 else 0.0, elasticity, mass,
             float(j_min), float(j_guard), n, iters) for c in cases]
    todo = sorted({k for k in keys if k not in _LIMITS})
    if todo:
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            for k, lim in zip(todo, _power_iteration(dx, [k[1] for k in todo], [k[2] for k in todo],
                                                     [k[3] for k in todo], elasticity, mass, j_min, j_guard, n,
                                                     iters)):
                _LIMITS[k] = lim
        finally:
            torch.set_num_threads(threads)
    return [_LIMITS[k] for k in keys]


def _power_iteration(dx: float, betas: list[float], eps: list[float], eps_x: list[float], elasticity: str,
                     mass: str, j_min: float, j_guard: float, n: int, iters: int) -> list[float]:
    """2 / omega_max per member of a batch of stretched patches (members never interact)."""
    B = len(betas)
    grid = Grid(nx=n, ny=n, dx=dx)
    model = make_model(grid, [0.1] * B, betas, elasticity=elasticity, mass=mass, j_min=j_min, j_guard=j_guard)
    phi = torch.ones(B, 1, n, n, dtype=torch.float64)
    _, g_c, _ = cell_weights(model, phi)
    M = nodal_mass(model, g_c)
    r = (torch.arange(n, dtype=torch.float64) - (n - 1) / 2) * dx  # node coordinate from the patch centre, x and y
    u0 = torch.zeros(B, 2, n, n, dtype=torch.float64)
    u0[:, 0] = torch.tensor(eps_x, dtype=torch.float64).view(B, 1, 1) * r.view(1, 1, -1)
    u0[:, 1] = torch.tensor(eps, dtype=torch.float64).view(B, 1, 1) * r.view(1, -1, 1)
    gen = torch.Generator().manual_seed(1)
    v = torch.randn(1, 2, n, n, dtype=torch.float64, generator=gen).expand(B, -1, -1, -1).clone()
    h = 1e-6
    lam = torch.zeros(B, dtype=torch.float64)
    for _ in range(iters):
        v = v / torch.linalg.vector_norm(v, dim=(1, 2, 3), keepdim=True)
        kv = -(elastic_force(model, u0 + h * v, g_c)[0] - elastic_force(model, u0 - h * v, g_c)[0]) / (2 * h)
        w = kv / M
        lam = (v * w).sum(dim=(1, 2, 3))
        v = w
    # |lambda|: a squeezed patch's tangent may be indefinite; the largest |eigenvalue| sets the explicit limit
    return [2.0 / (b**2 * abs(float(lv))) ** 0.5 for b, lv in zip(betas, lam)]


def elastic_dt_limit(dx: float, beta: float, eps: float, elasticity: str, mass: str, j_min: float = 0.2,
                     j_guard: float = 0.1, n: int = 24, iters: int = 300) -> float:
    """Largest stable dt (tau) of the u update for a strip stretched by eps (float64, CPU)."""
    return elastic_dt_limits(dx, [(beta, eps)], elasticity, mass, j_min, j_guard, n, iters)[0]


def _compressed_dets(elasticity: str, j_min: float, j_guard: float) -> list[float]:
    if elasticity != "neo_hookean":
        return [1.0]
    return [d for d in sorted({max(0.5 * j_guard, 0.01), j_guard, 0.5 * (j_guard + j_min), j_min, 1.5 * j_min, 0.5, 1.0})
            if d > 0]


def _squeezed_limit(dx: float, betas, elasticity: str, mass: str, j_min: float, j_guard: float,
                    stretch: float) -> float:
    """Smallest elastic limit (tau) over cells squeezed to det F in [J_guard/2, 1] while stretched by ``stretch``
    in the other direction (squeezed along y, stretched along x on the patch; the square patch is symmetric, so
    the other orientation gives the same limit to 1e-4)."""
    cases = [(b, d / stretch - 1.0, stretch - 1.0) for b in sorted(set(map(float, betas)))
             for d in _compressed_dets(elasticity, j_min, j_guard)]
    return min(elastic_dt_limits(dx, cases, elasticity, mass, j_min, j_guard, n=16, iters=150))


def compressed_dt_limit(dx: float, beta: float, elasticity: str, mass: str, j_min: float = 0.2,
                        j_guard: float = 0.1) -> float:
    """Smallest elastic limit (tau) over cells squeezed uniaxially to det F in [J_guard/2, 1].

    The neo-Hookean tangent grows as det F falls; the guard caps it below J_guard.
    """
    return _squeezed_limit(dx, [beta], elasticity, mass, j_min, j_guard, stretch=1.0)


def wake_dt_limit(dx: float, betas, elasticity: str, mass: str, j_min: float = 0.2, j_guard: float = 0.1,
                  stretch: float = WAKE_STRETCH) -> float:
    """The compressed limit of cells also stretched by ``stretch`` across (advisory: such cells occur, briefly,
    in a fast crack's broken wake)."""
    return _squeezed_limit(dx, betas, elasticity, mass, j_min, j_guard, stretch)


def dt_limits(dx: float, betas, eps_list, elasticity: str, mass: str, j_min: float = 0.2,
              j_guard: float = 0.1) -> dict[str, float]:
    """All limits (tau): elastic (stretched intact strip), compressed (worst squeezed cell), phi."""
    el = min(elastic_dt_limits(dx, [(float(b), float(e)) for b, e in zip(betas, eps_list)], elasticity, mass,
                               j_min, j_guard))
    comp = _squeezed_limit(dx, betas, elasticity, mass, j_min, j_guard, stretch=1.0)
    return {"elastic": el, "compressed": comp, "phi": phi_dt_limit(dx)}


def check_dt(dt: float, limits: dict[str, float]) -> None:
    """Refuse a dt above either stability limit with a message naming the limit."""
    for name, lim in limits.items():
        if dt > lim:
            raise ConfigError(
                f"time.dt={dt} tau is above the {name} stability limit {lim:.4g} tau of this scheme "
                f"(limits: " + ", ".join(f"{k} {v:.4g}" for k, v in limits.items()) + "); choose a smaller time.dt"
            )
