"""Static relaxation of u with phi held fixed (the clean initial state).

Minimises the elastic energy U_h(u; phi) over the free DOF by nonlinear
conjugate gradients (Polak-Ribiere+) with a Jacobi-like preconditioner
(the nodal sum of cell stiffness weights) and an exact Newton line search
along each direction (Hessian-vector product by a central difference of
the force). Runs in the model's dtype; use float64.
"""

from __future__ import annotations

import torch

from torchfrac.grid import cell_avg_T
from torchfrac.model import Model, cell_weights, elastic_force


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a * b).sum(dim=(1, 2, 3), keepdim=True)


def relax(model: Model, u: torch.Tensor, phi: torch.Tensor, tol: float = 1e-7, max_iter: int = 4000,
          check_every: int = 25) -> tuple[torch.Tensor, dict]:
    """Return u at static equilibrium and ``{"iterations", "residual"}`` (relative preconditioned residual)."""
    _, g_c, _ = cell_weights(model, phi)
    prec = 1.0 / cell_avg_T(g_c + model.residual, model.st)
    free = model.free

    def force(x):
        return elastic_force(model, x, g_c)[0]

    r = force(u)
    z = r * prec * free
    d = z
    rz = _dot(r, z)
    rz0 = rz.clamp(min=1e-300)
    it = 0
    res = 1.0
    while it < max_iter:
        it += 1
        h = 1e-7 / d.abs().amax(dim=(1, 2, 3), keepdim=True).clamp(min=1e-300)
        hd = -(force(u + h * d) - force(u - h * d)) / (2 * h)
        dhd = _dot(d, hd)
        alpha = torch.where(dhd > 0, _dot(r, d) / dhd.clamp(min=1e-300), torch.zeros_like(dhd))
        u = u + alpha * d
        r_new = force(u)
        z_new = r_new * prec * free
        rz_new = _dot(r_new, z_new)
        beta = ((_dot(z_new, r_new - r)) / rz.clamp(min=1e-300)).clamp(min=0.0)
        beta = torch.where(dhd > 0, beta, torch.zeros_like(beta))
        d = z_new + beta * d
        r, z, rz = r_new, z_new, rz_new
        if it % check_every == 0:
            res = float((rz / rz0).sqrt().max())
            if res < tol:
                break
    return u, {"iterations": it, "residual": float((rz / rz0).sqrt().max())}
