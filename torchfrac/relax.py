"""Static relaxation of u with phi held fixed (the clean initial state).

Minimises the elastic energy U_h(u; phi) over the free DOF by nonlinear
conjugate gradients (Polak-Ribiere+) with a Jacobi-like preconditioner
(the nodal sum of cell stiffness weights) and a safeguarded Newton line
search along each direction (Hessian-vector product by a central difference
of the force):

- the step is capped so that no node moves more than ``max_move`` (xi) in
  one iteration (a trust region: at large strain the energy is far from
  quadratic, and a Newton step from a small positive curvature can throw
  nodes of the soft, broken seed crack arbitrarily far);
- a step that raises the energy (beyond round-off) or gives a non-finite
  one is halved until it does not, and the CG direction is then restarted
  along the preconditioned force.

Without the safeguard the relaxation of a seed crack in a strip stretched
by 45 % (ell_0/xi = 2.9, G0/Gamma0 = 2, H = 20 xi) ran away (residual 1e12,
det F = -1e18) and the run diverged in its first tau. Runs in the model's
dtype; use float64.
"""

from __future__ import annotations

import torch

from torchfrac.grid import cell_avg_T
from torchfrac.model import Model, cell_weights, elastic_force, strain_energy


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a * b).sum(dim=(1, 2, 3), keepdim=True)


def _amax(a: torch.Tensor) -> torch.Tensor:
    return a.abs().amax(dim=(1, 2, 3), keepdim=True)


def relax(model: Model, u: torch.Tensor, phi: torch.Tensor, tol: float = 1e-7, max_iter: int = 4000,
          check_every: int = 25, max_move: float = 0.1, max_halvings: int = 40) -> tuple[torch.Tensor, dict]:
    """Return u at static equilibrium and ``{"iterations", "residual", "backtracks"}``.

    ``residual`` is the relative preconditioned residual sqrt(r.z / r0.z0) (the largest over members);
    ``backtracks`` counts the step halvings of the line-search safeguard. A member stops moving at the first
    check where its own residual is below ``tol``, so a batch member ends exactly where its solo run would.
    """
    _, g_c, _ = cell_weights(model, phi)
    w_c = g_c + model.residual
    prec = 1.0 / cell_avg_T(w_c, model.st)
    free = model.free
    eps_round = 64 * torch.finfo(u.dtype).eps

    def force(x):
        return elastic_force(model, x, g_c)[0]

    def energy(x):  # (e_c/mu) U_h's elastic part, per member [B, 1, 1, 1]
        Wc, _ = strain_energy(model, x, need_stress=False)
        return (model.grid.dx**2) * (w_c * Wc).sum(dim=(1, 2, 3), keepdim=True)

    r = force(u)
    e = energy(u)
    z = r * prec * free
    d = z
    rz = _dot(r, z)
    rz0 = rz.clamp(min=1e-300)
    it = 0
    backtracks = 0
    active = torch.ones_like(rz, dtype=torch.bool)
    while it < max_iter:
        it += 1
        d_max = _amax(d).clamp(min=1e-300)
        h = 1e-7 / d_max
        hd = -(force(u + h * d) - force(u - h * d)) / (2 * h)
        dhd = _dot(d, hd)
        rd = _dot(r, d)
        cap = max_move / d_max
        alpha = torch.where(dhd > 0, rd / dhd.clamp(min=1e-300), cap)
        alpha = torch.where((rd > 0) & active, torch.minimum(alpha, cap), torch.zeros_like(alpha))
        restart = torch.zeros_like(alpha, dtype=torch.bool)
        for _ in range(max_halvings):
            u_t = u + alpha * d
            e_t = energy(u_t)
            bad = ~torch.isfinite(e_t) | (e_t > e + eps_round * e.abs())
            if not bool(bad.any()):
                break
            backtracks += 1
            restart |= bad
            alpha = torch.where(bad, 0.5 * alpha, alpha)
        else:
            alpha = torch.where(bad, torch.zeros_like(alpha), alpha)
            u_t = u + alpha * d
            e_t = energy(u_t)
        u, e = u_t, e_t
        r_new = force(u)
        z_new = r_new * prec * free
        rz_new = _dot(r_new, z_new)
        beta = ((_dot(z_new, r_new - r)) / rz.clamp(min=1e-300)).clamp(min=0.0)
        beta = torch.where((dhd > 0) & ~restart, beta, torch.zeros_like(beta))
        d = z_new + beta * d
        r, z, rz = r_new, z_new, rz_new
        if it % check_every == 0:
            active = active & ((rz / rz0).sqrt() >= tol)
            if not bool(active.any()):
                break
    return u, {"iterations": it, "residual": float((rz / rz0).sqrt().max()), "backtracks": backtracks}
