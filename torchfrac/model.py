"""The discrete model: energies U_h, T_h, D_h and what follows from them.

Everything here is a pure function of tensors (no I/O), so it can be tested
against autograd and compiled.

Discrete Lagrangian (units e_c xi^2, cells c, nodes n, dx = grid spacing):

    U_h = dx^2 sum_c [ sum_e (D_e phi)^2 / 2 + (1 - g_c)
                       + (g_c + eta) <W>_c / (e_c/mu) ]
    T_h = 1 / (2 (e_c/mu) beta^2) sum_n |p_n|^2 / M_n,
    M_n = dx^2 sum_{c ~ n} (f_c + eta_m) / 4
    D_h = dx^2 sum_n V_n (dphi_n/dt)^2

``D_e`` are the four edge differences of a cell, ``g_c = g(phi_c)`` with
``phi_c`` the mean of the cell's four nodes, ``<W>_c`` the mean of W over the
cell's four corner triangles (each triangle: F from the two edges meeting at
its right-angle corner), ``V_n`` the node's area fraction (1 inside, 1/2 on
an edge, 1/4 at a corner). ``eta`` (``material.residual``) is a residual
stiffness of broken cells; with f = g the mass carries the same ``eta``, so
stiffness and mass stay in proportion and the wave speed is beta everywhere.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torchfrac.errors import ConfigError
from torchfrac.grid import Grid, Stencils, cell_avg, cell_avg_T, edge_diff, edge_div
from torchfrac.materials import get_material

MASS_OPTIONS = ("degraded", "constant")


def g_fn(phi: torch.Tensor) -> torch.Tensor:
    """Degradation g(phi) = 4 phi^3 - 3 phi^4."""
    p2 = phi * phi
    return p2 * phi * (4.0 - 3.0 * phi)


def dg_fn(phi: torch.Tensor) -> torch.Tensor:
    """g'(phi) = 12 phi^2 (1 - phi)."""
    return 12.0 * phi * phi * (1.0 - phi)


@dataclass(frozen=True)
class Model:
    """Static description of a batch: grid, stencils, per-member parameters.

    - ``ec``: ``[B, 1, 1, 1]`` e_c/mu; ``beta``: ``[B, 1, 1, 1]`` tau c_s / xi.
    - ``free``: ``[1, 2, ny, nx]`` 1 on free displacement DOF, 0 on held ones.
    - ``area``: ``[1, 1, ny, nx]`` node area fraction V_n.
    - ``elasticity``: name of the strain-energy law; ``mass``: ``degraded``
      (f = g) or ``constant`` (f = 1); ``j_min``, ``j_guard``; ``residual`` (eta);
      ``void_quench``: zero the momentum of void nodes after each step
      (:func:`void_mask`; docs/numerics.md "Void nodes");
      ``phi_keep`` (theta): a step lowers phi to no less than theta phi
      (the predictor half step to sqrt(theta) phi); 0 turns the limit off.
    """

    grid: Grid
    st: Stencils
    ec: torch.Tensor
    beta: torch.Tensor
    free: torch.Tensor
    area: torch.Tensor
    elasticity: str = "neo_hookean"
    mass: str = "degraded"
    j_min: float = 0.2
    j_guard: float = 0.1
    residual: float = 1e-6
    void_quench: bool = True
    phi_keep: float = 0.5

    @property
    def quenches(self) -> bool:
        """Whether the step zeroes void momentum (only with f = g: with f = 1 no node is void)."""
        return self.void_quench and self.mass == "degraded"

    @property
    def material(self) -> Callable:
        """The strain-energy function ``W, P = material(F11, F12, F21, F22)``."""
        return get_material(self.elasticity)

    @property
    def dtype(self) -> torch.dtype:
        return self.ec.dtype

    @property
    def device(self) -> torch.device:
        return self.ec.device


def _triangle_F(E: torch.Tensor):
    """F of the four corner triangles (SW, SE, NW, NE) from edge differences ``[B, 8, ...]``."""
    ux, uy = E[:, 0:4], E[:, 4:8]
    F11 = 1.0 + ux[:, 0:2].repeat_interleave(2, dim=1)
    F12 = ux[:, 2:4].repeat(1, 2, 1, 1)
    F21 = uy[:, 0:2].repeat_interleave(2, dim=1)
    F22 = 1.0 + uy[:, 2:4].repeat(1, 2, 1, 1)
    return F11, F12, F21, F22


def _edge_stress(P) -> torch.Tensor:
    """dW_mean/dE for the eight edge differences, from triangle stresses ``[B, 4, ...]``."""
    P11, P12, P21, P22 = P
    b, _, h, w = P11.shape

    def xs(q):  # bottom edge: SW + SE; top edge: NW + NE
        return q.view(b, 2, 2, h, w).sum(dim=2)

    def ys(q):  # left edge: SW + NW; right edge: SE + NE
        return q.view(b, 2, 2, h, w).sum(dim=1)

    return 0.25 * torch.cat([xs(P11), ys(P12), xs(P21), ys(P22)], dim=1)


def cell_weights(model: Model, phi: torch.Tensor):
    """Cell mean phi_c, g(phi_c) and g'(phi_c), each ``[B, 1, ny-1, nx-1]``."""
    pc = cell_avg(phi, model.st)
    return pc, g_fn(pc), dg_fn(pc)


def strain_energy(model: Model, u: torch.Tensor, need_stress: bool = True):
    """Cell-mean ``<W>_c`` ``[B, 1, ...]`` and, optionally, the edge stress ``[B, 8, ...]``: the torch
    formulas (the C++ kernel's one-pass <W>_c for diagnostics is :func:`torchfrac.kernels.cell_energy`)."""
    E = edge_diff(u, model.st)
    W, P = model.material(*_triangle_F(E), j_min=model.j_min, j_guard=model.j_guard, need_stress=need_stress)
    Wc = W.mean(dim=1, keepdim=True)
    return Wc, (_edge_stress(P) if need_stress else None)


def stress_force(model: Model, sig: torch.Tensor, g_c: torch.Tensor) -> torch.Tensor:
    """Force ``-(e_c/mu) dU_h/du`` (mu xi) from the edge stress of u and the cell weights g_c."""
    force = -(model.grid.dx**2) * edge_div((g_c + model.residual) * sig, model.st)
    return force * model.free


def elastic_force(model: Model, u: torch.Tensor, g_c: torch.Tensor):
    """Force ``-(e_c/mu) dU_h/du`` (mu xi) and the cell energy ``<W>_c`` it came with."""
    Wc, sig = strain_energy(model, u)
    return stress_force(model, sig, g_c), Wc


def nodal_mass(model: Model, g_c: torch.Tensor) -> torch.Tensor:
    """Lumped mass ``M_n = dx^2 sum_c (f_c + eta) / 4``, ``[B, 1, ny, nx]`` (xi^2)."""
    if model.mass == "degraded":
        fc = g_c + model.residual
    else:
        fc = torch.ones_like(g_c)
    return model.grid.dx**2 * cell_avg_T(fc, model.st)


def void_mask(model: Model, M: torch.Tensor) -> torch.Tensor:
    """Void nodes: lumped mass below twice its floor ``dx^2 V_n eta`` (every cell around them broken).

    ``M`` is the nodal mass ``[B, 1, ny, nx]``; with f = g, M < 2 dx^2 V_n eta means the mean g of the
    node's cells is below eta (phi_c below about 0.006 in all of them).
    """
    return M < (2.0 * model.grid.dx**2 * model.residual) * model.area


def quench_void(model: Model, p: torch.Tensor, M: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Zero the momentum of void nodes; return it and the kinetic energy removed ``[B]`` (e_c xi^2)."""
    keep = torch.where(void_mask(model, M), 0.0, 1.0)
    ke = (p * p).sum(dim=1, keepdim=True) / M
    removed = ((1.0 - keep) * ke).sum(dim=(1, 2, 3)) / (2.0 * model.ec.view(-1) * model.beta.view(-1) ** 2)
    return p * keep, removed


def phi_rate(model: Model, phi: torch.Tensor, v: torch.Tensor, Wc: torch.Tensor, dg_c: torch.Tensor) -> torch.Tensor:
    """Unconstrained phi-rate ``(-dU_h/dphi + dT_h/dphi|_v) / (2 dx^2 V_n)`` (1/tau).

    ``v`` is the nodal velocity ``[B, 2, ny, nx]`` (xi/tau); ``Wc`` the cell
    energy at the same u.
    """
    st = model.st
    lap = -edge_div(edge_diff(phi, st), st)
    drive = cell_avg_T(dg_c * (Wc / model.ec - 1.0), st)
    r = lap - drive
    if model.mass == "degraded":
        v2 = (v * v).sum(dim=1, keepdim=True)
        r = r + cell_avg_T(dg_c * cell_avg(v2, st), st) / (2.0 * model.ec * model.beta**2)
    return r / (2.0 * model.area)


def velocity(model: Model, p: torch.Tensor, g_c: torch.Tensor) -> torch.Tensor:
    """Nodal velocity ``p / M`` (xi/tau)."""
    return p / nodal_mass(model, g_c)


# Energies (for diagnostics and tests): per member, shape [B], units e_c xi^2.

def _cell_sum(x: torch.Tensor) -> torch.Tensor:
    return x.sum(dim=(1, 2, 3))


def elastic_density(model: Model, u: torch.Tensor, phi: torch.Tensor, Wc: torch.Tensor | None = None) -> torch.Tensor:
    """Cell densities ``(g_c + eta) <W>_c / (e_c/mu)`` ``[B, 1, ny-1, nx-1]`` (e_c) of the elastic energy (``Wc``:
    <W>_c of u where the caller has it, e.g. from :func:`torchfrac.kernels.cell_energy`)."""
    _, g_c, _ = cell_weights(model, phi)
    if Wc is None:
        Wc, _ = strain_energy(model, u, need_stress=False)
    return (g_c + model.residual) * Wc / model.ec


def surface_density(model: Model, phi: torch.Tensor) -> torch.Tensor:
    """Cell densities ``sum_e (D_e phi)^2 / 2 + 1 - g_c`` ``[B, 1, ny-1, nx-1]`` (e_c) of the surface energy."""
    E = edge_diff(phi, model.st)
    _, g_c, _ = cell_weights(model, phi)
    return 0.5 * (E * E).sum(dim=1, keepdim=True) + (1.0 - g_c)


def elastic_energy(model: Model, u: torch.Tensor, phi: torch.Tensor, Wc: torch.Tensor | None = None) -> torch.Tensor:
    """``dx^2 sum_c (g_c + eta) <W>_c / (e_c/mu)`` (``Wc`` as in :func:`elastic_density`)."""
    return model.grid.dx**2 * _cell_sum(elastic_density(model, u, phi, Wc))


def surface_energy(model: Model, phi: torch.Tensor) -> torch.Tensor:
    """Fracture-surface energy ``dx^2 sum_c [ sum_e (D_e phi)^2 / 2 + 1 - g_c ]``."""
    return model.grid.dx**2 * _cell_sum(surface_density(model, phi))


def potential_energy(model: Model, u: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """U_h = elastic + surface energy."""
    return elastic_energy(model, u, phi) + surface_energy(model, phi)


def kinetic_energy(model: Model, p: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """``T_h = sum_n |p_n|^2 / M_n / (2 (e_c/mu) beta^2)``."""
    _, g_c, _ = cell_weights(model, phi)
    M = nodal_mass(model, g_c)
    t = (p * p).sum(dim=1, keepdim=True) / M
    return _cell_sum(t) / (2.0 * model.ec.view(-1) * model.beta.view(-1) ** 2)


def kinetic_energy_v(model: Model, v: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """T_h written with velocities, ``sum_n M_n |v_n|^2 / (2 (e_c/mu) beta^2)``."""
    _, g_c, _ = cell_weights(model, phi)
    M = nodal_mass(model, g_c)
    t = M * (v * v).sum(dim=1, keepdim=True)
    return _cell_sum(t) / (2.0 * model.ec.view(-1) * model.beta.view(-1) ** 2)


def make_model(grid: Grid, ec, beta, *, elasticity: str = "neo_hookean", mass: str = "degraded", j_min: float = 0.2,
               j_guard: float = 0.1,
               residual: float = 1e-6, void_quench: bool = True, phi_keep: float = 0.5,
               free: torch.Tensor | None = None,
               stencil: str = "shift",
               dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu") -> Model:
    """Build a Model; ``ec`` and ``beta`` are per-member sequences (length B)."""
    get_material(elasticity)
    if mass not in MASS_OPTIONS:
        raise ConfigError(f"material.mass={mass!r} is unknown; allowed: {list(MASS_OPTIONS)}")
    st = Stencils.build(grid.dx, dtype, device, stencil)
    ec_t = torch.as_tensor(ec, dtype=dtype, device=device).reshape(-1, 1, 1, 1)
    beta_t = torch.as_tensor(beta, dtype=dtype, device=device).reshape(-1, 1, 1, 1)
    if free is None:
        free = torch.ones(1, 2, grid.ny, grid.nx, dtype=dtype, device=device)
    ones = torch.ones(1, 1, grid.ny - 1, grid.nx - 1, dtype=dtype, device=device)
    area = cell_avg_T(ones, st)
    return Model(grid=grid, st=st, ec=ec_t, beta=beta_t, free=free.to(dtype=dtype, device=device), area=area,
                 elasticity=elasticity, mass=mass, j_min=j_min, j_guard=j_guard, residual=residual,
                 void_quench=void_quench, phi_keep=float(phi_keep))
