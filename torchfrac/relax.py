"""Static relaxation of u with phi held fixed (the clean initial state), coarse to fine.

The elastic energy U_h(u; phi) is minimised over the free DOF by nonlinear
conjugate gradients (Polak-Ribiere+) with a Jacobi-like preconditioner (the
nodal sum of cell stiffness weights) and a safeguarded Newton line search along
each direction (Hessian-vector product by a one-sided difference of the force):

- the step is capped so that no node moves more than ``max_move`` (xi) in
  one iteration (a trust region: at large strain the energy is far from
  quadratic, and a Newton step from a small positive curvature can throw
  nodes of the soft, broken seed crack arbitrarily far);
- a step that raises the energy (beyond round-off) or gives a non-finite
  one is halved until it does not, and the CG direction is then restarted
  along the preconditioned force.

Jacobi-preconditioned CG needs a number of iterations that grows with the
number of cells across the strip (the condition number grows as (H/dx)^2),
and each iteration costs a pass over the grid, so a single-grid relaxation
costs about N^1.5. :func:`relax` therefore runs a **cascade** (coarse-to-fine
continuation, "cascadic CG"): the same energy is relaxed first on grids 2, 4,
8, ... times coarser (down to ``coarsest`` cells across), each start being the
coarser solution interpolated bilinearly, so that the fine grid only has to
remove the short-wavelength error the coarse grids cannot represent. A coarse
grid spans the same strip with ``ceil(n/2)`` cells per direction (cells
slightly rectangular where n is odd), the same held DOF, and a phi restricted
so that the crack stays a cut: the minimum of the fine phi over the coarse
node's extent in y (half a coarse cell either side), then sampled bilinearly
in x and y. The finest grid's stopping test is unchanged: its preconditioned
residual relative to that of the start (``tol``), so the equilibrium is the
same as a single-grid relaxation's (docs/numerics.md, "Static relaxation").

The force and cell energy of a grid (:class:`Level`) and the phase flow's steps (:func:`phi_flow`) run in
the fused C++ library (:mod:`torchfrac.kernels.cpu_kernel`) for CPU float fields where it builds and no
gradient is wanted, else as torch operations; both give the same numbers to round-off (about 5-7x faster
relaxations on this project's 2-core CPU, docs/performance.md).

Without the safeguard the relaxation of a seed crack in a strip stretched
by 45 % (ell_0/xi = 2.9, G0/Gamma0 = 2, H = 20 xi) ran away (residual 1e12,
det F = -1e18) and the run diverged in its first tau. Runs in the model's
dtype; use float64.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from torchfrac.grid import _EDGE_KERNELS, Stencils, cell_avg_T, edge_diff, edge_div
from torchfrac.kernels import cell_energy, cpu_kernel
from torchfrac.materials import MATERIALS
from torchfrac.model import Model, _edge_stress, _triangle_F, cell_weights, dg_fn, strain_energy
from torchfrac.stability import phi_dt_limit

Pause = Callable[..., bool]
"""A relaxation's pause hook: called where the relaxation can be continued, True to stop it there."""

MIN_LEVELS = 3
"""Fewest grids for which :func:`relax` uses multigrid. On a grid with fewer than about 4 x ``coarsest`` cells
across, one coarse level cannot represent a wide-open crack well (a 40-cell strip stretched by 75 % needed 46
V-cycles, 4x the time of the single-grid PCG), and the single grid is cheap there anyway."""


@dataclass(frozen=True)
class Level:
    """The elastic problem on one grid of the cascade.

    ``nx, ny`` nodes, cell sizes ``hx, hy`` (xi), ``st`` its edge stencils, ``w`` the cell stiffness
    weights ``g(phi_c) + eta`` ``[B, 1, ny-1, nx-1]``, ``free`` ``[1, 2, ny, nx]``, ``law`` the
    strain-energy function with ``j_min``/``j_guard``. With ``kernel`` (default) the force and the cell energy
    of CPU float fields come from the fused C++ kernel (:func:`torchfrac.kernels.cpu_kernel.elastic`, the
    same formulas in one pass, equal to round-off) where it can be built; otherwise from torch operations.
    """

    nx: int
    ny: int
    hx: float
    hy: float
    st: Stencils
    w: torch.Tensor
    free: torch.Tensor
    law: Callable
    j_min: float
    j_guard: float
    kernel: bool = True

    def _kernel_law(self, u: torch.Tensor) -> str | None:
        """The law's name where the C++ kernel evaluates this level's fields ``u``, else None."""
        name = next((k for k, f in MATERIALS.items() if f is self.law), None)
        return name if self.kernel and name is not None and cpu_kernel.elastic_law(name, u) else None

    def strain(self, u: torch.Tensor, need_stress: bool = True):
        E = edge_diff(u, self.st)
        W, P = self.law(*_triangle_F(E), j_min=self.j_min, j_guard=self.j_guard, need_stress=need_stress)
        return W.mean(dim=1, keepdim=True), (_edge_stress(P) if need_stress else None)

    def force(self, u: torch.Tensor) -> torch.Tensor:
        """``-dU/du`` (mu xi units) on the free DOF; on the finest level :func:`model.elastic_force`."""
        law = self._kernel_law(u)
        if law is not None:
            f, _ = cpu_kernel.elastic(u, self.w, self.free, self.hx, self.hy, law, self.j_min, self.j_guard)
            return f
        _, sig = self.strain(u)
        return -(self.hx * self.hy) * edge_div(self.w * sig, self.st) * self.free

    def energy(self, u: torch.Tensor) -> torch.Tensor:
        """(e_c/mu) times the elastic part of U_h, per member ``[B, 1, 1, 1]``."""
        law = self._kernel_law(u)
        if law is not None:
            _, Wc = cpu_kernel.elastic(u, None, None, self.hx, self.hy, law, self.j_min, self.j_guard,
                                       need_force=False, need_energy=True)
        else:
            Wc, _ = self.strain(u, need_stress=False)
        return (self.hx * self.hy) * member_sum(self.w * Wc)

    def preconditioner(self) -> torch.Tensor:
        return 1.0 / cell_avg_T(self.w, self.st)


def fine_level(model: Model, phi: torch.Tensor) -> Level:
    """The model's own grid as a :class:`Level`."""
    _, g_c, _ = cell_weights(model, phi)
    dx = model.grid.dx
    return Level(model.grid.nx, model.grid.ny, dx, dx, model.st, g_c + model.residual, model.free, model.material,
                 model.j_min, model.j_guard)


def _stencils(hx: float, hy: float, like: torch.Tensor) -> Stencils:
    k = torch.tensor(_EDGE_KERNELS, dtype=torch.float64).unsqueeze(1)
    k[0:2] /= hx
    k[2:4] /= hy
    avg = torch.full((1, 1, 2, 2), 0.25, dtype=torch.float64)
    kw = {"dtype": like.dtype, "device": like.device}
    return Stencils(edge1=k.to(**kw), edge2=torch.cat([k, k]).to(**kw), avg=avg.to(**kw), dx=hx, backend="conv")


def _sample(field: torch.Tensor, nx: int, ny: int) -> torch.Tensor:
    """Bilinear values of a node field ``[B, C, ny0, nx0]`` at the nodes of an ``nx x ny`` grid on the same strip."""
    B = field.shape[0]
    xs = torch.linspace(-1.0, 1.0, nx, dtype=field.dtype, device=field.device)
    ys = torch.linspace(-1.0, 1.0, ny, dtype=field.dtype, device=field.device)
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    grid = torch.stack([gx, gy], dim=-1).expand(B, ny, nx, 2)
    return F.grid_sample(field, grid, mode="bilinear", padding_mode="border", align_corners=True)


def coarse_level(model: Model, phi: torch.Tensor, nx: int, ny: int, free_fn: Callable[[int, int], torch.Tensor]
                 ) -> Level:
    """The model's energy on an ``nx x ny`` node grid of the same strip, with phi restricted as a cut (module doc)."""
    g = model.grid
    hx, hy = g.W / (nx - 1), g.H / (ny - 1)
    r = math.floor(0.5 * hy / g.dx)
    pooled = -F.max_pool2d(-phi, kernel_size=(2 * r + 1, 1), stride=1, padding=(r, 0)) if r > 0 else phi
    phi_c = _sample(pooled, nx, ny)
    st = _stencils(hx, hy, phi)
    pc = F.conv2d(phi_c, st.avg)
    g_c = pc * pc * pc * (4.0 - 3.0 * pc)
    return Level(nx, ny, hx, hy, st, g_c + model.residual, free_fn(nx, ny), model.material, model.j_min, model.j_guard)


def strip_free(nx: int, ny: int, like: torch.Tensor, hold_right: bool = False) -> torch.Tensor:
    """The strip's held DOF (top/bottom rows, u_x of the left/right columns; with ``hold_right`` u_y of the
    right column too, a treadmill's grip) on an ``nx x ny`` grid."""
    m = torch.ones(1, 2, ny, nx, dtype=like.dtype, device=like.device)
    m[:, :, 0, :] = 0
    m[:, :, -1, :] = 0
    m[:, 0, :, 0] = 0
    m[:, 0, :, -1] = 0
    if hold_right:
        m[:, 1, :, -1] = 0
    return m


def holds_right(model: Model) -> bool:
    """True when the model's free mask holds u_y of the right column (a treadmill), so coarse grids must too."""
    return bool((model.free[..., 1, :, -1] == 0).all())


def member_sum(x: torch.Tensor) -> torch.Tensor:
    """The sum over each member's fields ``[B, C, ny, nx] -> [B, 1, 1, 1]``, the same to the bit on any thread
    count: each row is summed whole by one thread, then the rows (too few to be split among threads). torch's
    one-step sum over C, ny and nx splits a member's elements among the threads, so its rounding, and with it the
    relaxed start, depended on ``solver.threads`` (docs/numerics.md)."""
    return x.sum(dim=3, keepdim=True).sum(dim=(1, 2), keepdim=True)


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return member_sum(a * b)


def _amax(a: torch.Tensor) -> torch.Tensor:
    return a.abs().amax(dim=(1, 2, 3), keepdim=True)


def cg(level: Level, u: torch.Tensor, tol: float = 1e-7, max_iter: int = 4000, check_every: int = 25,
       max_move: float = 0.1, max_halvings: int = 40, rz_ref: torch.Tensor | None = None
       ) -> tuple[torch.Tensor, dict]:
    """Nonlinear PCG on one level; return u and ``{"iterations", "residual", "backtracks", "rz0"}``.

    The residual is sqrt(r.z / rz_ref) (largest over members) with ``rz_ref`` the start's r.z unless given;
    a member stops moving at the first check where its own residual is below ``tol``.
    """
    prec = level.preconditioner()
    free = level.free
    eps_round = 64 * torch.finfo(u.dtype).eps
    r = level.force(u)
    z = r * prec * free
    d = z
    rz = _dot(r, z)
    rz0 = rz.clamp(min=1e-300) if rz_ref is None else rz_ref
    it = 0
    backtracks = 0
    active = (rz / rz0).sqrt() >= tol
    while it < max_iter and bool(active.any()):
        it += 1
        d_max = _amax(d).clamp(min=1e-300)
        h = 1e-7 / d_max
        hd = -(level.force(u + h * d) - r) / h
        dhd = _dot(d, hd)
        rd = _dot(r, d)
        cap = max_move / d_max
        alpha = torch.where(dhd > 0, rd / dhd.clamp(min=1e-300), cap)
        alpha = torch.where((rd > 0) & active, torch.minimum(alpha, cap), torch.zeros_like(alpha))
        restart = torch.zeros_like(alpha, dtype=torch.bool)
        u_t = u + alpha * d
        r_new = level.force(u_t)
        # accept where the trapezoidal estimate alpha/2 (phi'(0) + phi'(alpha)) of the energy change along d is
        # not positive (exact for a quadratic energy); elsewhere halve alpha until the energy itself decreases
        slope = _dot(r_new, d)
        bad = ~(torch.isfinite(slope) & (slope + rd >= 0)) & (alpha > 0)
        if bool(bad.any()):
            e = level.energy(u)
            for _ in range(max_halvings):
                backtracks += 1
                restart |= bad
                alpha = torch.where(bad, 0.5 * alpha, alpha)
                e_t = level.energy(u + alpha * d)
                bad = bad & (~torch.isfinite(e_t) | (e_t > e + eps_round * e.abs()))
                if not bool(bad.any()):
                    break
            alpha = torch.where(bad, torch.zeros_like(alpha), alpha)
            u_t = u + alpha * d
            r_new = level.force(u_t)
        u = u_t
        z_new = r_new * prec * free
        rz_new = _dot(r_new, z_new)
        beta = ((_dot(z_new, r_new - r)) / rz.clamp(min=1e-300)).clamp(min=0.0)
        beta = torch.where((dhd > 0) & ~restart, beta, torch.zeros_like(beta))
        d = z_new + beta * d
        r, z, rz = r_new, z_new, rz_new
        if it % check_every == 0:
            active = active & ((rz / rz0).sqrt() >= tol)
    return u, {"iterations": it, "residual": float((rz / rz0).sqrt().max()), "backtracks": backtracks, "rz0": rz0}


def cascade_shapes(nx: int, ny: int, coarsest: int) -> list[tuple[int, int]]:
    """Node counts of the grids of the cascade, finest first: cells halved (rounded up) per direction
    while the coarser grid keeps at least ``coarsest`` cells in both directions."""
    shapes = [(nx, ny)]
    while True:
        n_x, n_y = shapes[-1][0] - 1, shapes[-1][1] - 1
        cx = math.ceil(n_x / 2)
        cy = 2 * round((n_y / 2 - 1) / 2) + 1 if n_y % 2 else math.ceil(n_y / 2)  # odd stays odd
        if min(cx, cy) < coarsest:
            return shapes
        shapes.append((cx + 1, cy + 1))


@dataclass(frozen=True)
class _Shifted:
    """A level's problem with a linear term: minimise E(u) - <tau, u> (the FAS coarse problem)."""

    level: Level
    tau: torch.Tensor

    @property
    def free(self) -> torch.Tensor:
        return self.level.free

    def force(self, u: torch.Tensor) -> torch.Tensor:
        return self.level.force(u) + self.tau

    def energy(self, u: torch.Tensor) -> torch.Tensor:
        return self.level.energy(u) - _dot(self.tau, u)

    def preconditioner(self) -> torch.Tensor:
        return self.level.preconditioner()


def _prolong(x: torch.Tensor, fine: Level) -> torch.Tensor:
    """Bilinear interpolation P of a coarse node field to ``fine``'s nodes (its free DOF)."""
    return _sample(x, fine.nx, fine.ny) * fine.free


def _restrict(f: torch.Tensor, coarse: Level, fine: Level) -> torch.Tensor:
    """P^T of a fine nodal force (the exact transpose of :func:`_prolong`, through autograd), on ``coarse``'s
    free DOF."""
    with torch.enable_grad():
        x = torch.zeros(f.shape[0], f.shape[1], coarse.ny, coarse.nx, dtype=f.dtype, device=f.device,
                        requires_grad=True)
        (g,) = torch.autograd.grad((_prolong(x, fine) * f).sum(), x)
    return g * coarse.free


def _backtrack(prob, u: torch.Tensor, step: torch.Tensor, max_halvings: int) -> torch.Tensor:
    """``u + a step``, a = 1 halved (per member) while the energy is not finite or rises by more than twice the
    first-order change ``|f . step|`` (beyond round-off).

    The coarse-grid correction of a strongly nonlinear problem (a wide-open crack at large strain) can
    overshoot badly; this rejects such corrections but keeps those that raise the energy a little while they
    remove most of the residual (halving every energy increase slowed the 1.5M-node strip from 6 to 12
    V-cycles; the 30 % strain strip of docs/notes/relaxation-multigrid.md needs the safeguard: 20 V-cycles without,
    8 with).
    """
    e = prob.energy(u)
    slack = 2.0 * _dot(prob.force(u), step).abs() + 64 * torch.finfo(u.dtype).eps * e.abs()
    a = torch.ones_like(e)
    for _ in range(max_halvings):
        e_t = prob.energy(u + a * step)
        bad = ~torch.isfinite(e_t) | (e_t > e + slack * a)
        if not bool(bad.any()):
            return u + a * step
        a = torch.where(bad, 0.5 * a, a)
    return u + torch.where(bad, torch.zeros_like(a), a) * step


def _vcycle(levels: list[Level], k: int, u: torch.Tensor, tau: torch.Tensor, smooth: int, kw: dict
            ) -> tuple[torch.Tensor, int]:
    """One FAS V-cycle for ``min E_k(u) - <tau, u>`` on level k; returns u and level k's iterations."""
    prob = _Shifted(levels[k], tau)
    if k == len(levels) - 1:
        u, info = cg(prob, u, tol=1e-3, **{**kw, "max_iter": 40 * smooth})
        return u, info["iterations"]
    u, info = cg(prob, u, tol=0.0, **{**kw, "max_iter": smooth})
    its = info["iterations"]
    c = levels[k + 1]
    uc0 = _sample(u, c.nx, c.ny)
    tau_c = _restrict(prob.force(u), c, levels[k]) - c.force(uc0)
    uc, _ = _vcycle(levels, k + 1, uc0, tau_c, smooth, kw)
    u = _backtrack(prob, u, _prolong(uc - uc0, levels[k]), kw["max_halvings"])
    u, info = cg(prob, u, tol=0.0, **{**kw, "max_iter": smooth})
    return u, its + info["iterations"]


def _residual(level: Level, u: torch.Tensor, rz0: torch.Tensor) -> torch.Tensor:
    r = level.force(u)
    return (_dot(r, r * level.preconditioner() * level.free) / rz0).sqrt()


def mirror_members(u: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """``[B]`` bool: members whose phi and u are exactly mirror-symmetric about y = 0 (phi and u_x even,
    u_y odd in y)."""
    def even(x):
        return (x == x.flip(-2)).flatten(1).all(dim=1)

    return even(phi[:, 0]) & even(u[:, 0]) & (u[:, 1] == -u[:, 1].flip(-2)).flatten(1).all(dim=1)


def symmetrize(u: torch.Tensor, phi: torch.Tensor | None, which: torch.Tensor):
    """Project the members ``which`` onto the mirror-symmetric fields (their even / odd parts).

    A relaxation of a symmetric state is symmetric in exact arithmetic; in floating point the round-off
    of sums is not, and where the residual stiffness of broken cells (1e-6) makes the preconditioner large,
    CG lets it grow to 1e-10 in u and 1e-9 in phi. Without noise a run must stay mirror-symmetric (the
    oscillatory instability would grow from that seed), so the relaxations end with this projection.
    """
    if not bool(which.any()):
        return u, phi
    w4 = which.view(-1, 1, 1, 1)
    us = torch.cat([0.5 * (u[:, 0:1] + u[:, 0:1].flip(-2)), 0.5 * (u[:, 1:2] - u[:, 1:2].flip(-2))], dim=1)
    u = torch.where(w4, us, u)
    if phi is not None:
        phi = torch.where(w4, 0.5 * (phi + phi.flip(-2)), phi)
    return u, phi


def reference_residual(model: Model, u: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """r0.z0 ``[B, 1, 1, 1]`` of a state (the reference of the relative residual of :func:`relax`)."""
    fine = fine_level(model, phi)
    r0 = fine.force(u)
    return _dot(r0, r0 * fine.preconditioner() * fine.free).clamp(min=1e-300)


def relax(model: Model, u: torch.Tensor, phi: torch.Tensor, tol: float = 1e-7, max_iter: int = 4000,
          check_every: int = 25, max_move: float = 0.1, max_halvings: int = 40, multigrid: bool = True,
          coarsest: int = 16, smooth: int = 5, free_fn: Callable[[int, int], torch.Tensor] | None = None,
          rz_ref: torch.Tensor | None = None, mirror: torch.Tensor | None = None, done: tuple[int, int] = (0, 0),
          pause: Pause | None = None, max_cycles: int | None = None) -> tuple[torch.Tensor, dict]:
    """Return u at static equilibrium and ``{"iterations", "residual", "backtracks", "cycles"}``.

    ``residual`` is the relative preconditioned residual sqrt(r.z / r0.z0) on the model's grid (the largest over
    members), r0 that of the given u. With ``multigrid`` (module doc) the grid hierarchy goes down to
    ``coarsest`` cells in each direction, each V-cycle smooths ``smooth`` PCG iterations before and after the
    coarse correction, and ``iterations`` counts the fine grid's PCG iterations (at most ``max_iter``);
    without it (or on a grid too small to coarsen) it is the single-grid PCG of :func:`cg`. ``max_cycles`` (multigrid
    only) also stops it after that many V-cycles, converged or not (``residual`` says how far it got).
    ``free_fn(nx, ny)`` gives a coarse grid's free mask (default: the strip's held rows and rollers, and the right
    column's u_y where the fine grid holds it). A member stops at the first
    check (every ``check_every`` iterations, every cycle) where its own residual is below ``tol``, so a batch
    member ends exactly where its solo run would. ``rz_ref`` (from :func:`reference_residual`) replaces the
    given u's r0.z0 as the reference, for a warm start that must reach the same equilibrium as a cold one.

    Stopping and going on (multigrid only): ``pause(u, iterations, cycles)`` is called after each V-cycle; when
    it returns True the relaxation stops there and returns that u, not yet projected onto the mirror-symmetric
    fields, with ``stopped`` True in the info. ``relax(model, u, phi, ..., rz_ref=, mirror=, done=(iterations,
    cycles))`` with that u, the reference and mirror mask of the first call (:func:`reference_residual`,
    :func:`mirror_members` of its u) goes on to bitwise the result of an uninterrupted relaxation.
    """
    mirror = mirror_members(u, phi) if mirror is None else mirror
    fine = fine_level(model, phi)
    kw = {"check_every": check_every, "max_move": max_move, "max_halvings": max_halvings}
    shapes = cascade_shapes(model.grid.nx, model.grid.ny, coarsest) if multigrid else []
    if len(shapes) < MIN_LEVELS:
        u, info = cg(fine, u, tol=tol, max_iter=max_iter, rz_ref=rz_ref, **kw)
        return symmetrize(u, None, mirror)[0], {"iterations": info["iterations"], "residual": info["residual"],
                                                "backtracks": info["backtracks"], "cycles": 0}
    hold = holds_right(model)
    free_fn = free_fn or (lambda nx, ny: strip_free(nx, ny, u, hold))
    levels = [fine] + [coarse_level(model, phi, nx, ny, free_fn) for nx, ny in shapes[1:]]
    rz0 = reference_residual(model, u, phi) if rz_ref is None else rz_ref
    res = _residual(fine, u, rz0)
    active = res >= tol
    zero = torch.zeros_like(u)
    its, cycles = done
    more_cycles = max_cycles if max_cycles is not None else math.inf
    while bool(active.any()) and its < max_iter and cycles < more_cycles:
        new, n = _vcycle(levels, 0, u, zero, smooth, kw)
        its += n
        cycles += 1
        u = torch.where(active.view(-1, 1, 1, 1), new, u)
        res = torch.where(active, _residual(fine, u, rz0), res)
        active = active & (res >= tol)
        if pause is not None and bool(active.any()) and its < max_iter and cycles < more_cycles \
                and pause(u, its, cycles):
            return u, {"iterations": its, "residual": float(res.max()), "backtracks": 0, "cycles": cycles,
                       "stopped": True}
    return symmetrize(u, None, mirror)[0], {"iterations": its, "residual": float(res.max()), "backtracks": 0,
                                            "cycles": cycles}


def relax_pausable(model: Model, u: torch.Tensor, phi: torch.Tensor, tol: float = 1e-7, pause: Pause | None = None,
                   carry: dict | None = None, **kw) -> tuple[torch.Tensor, dict]:
    """:func:`relax` (the ``relaxed`` start) with :func:`relax_joint`'s ``pause(carry)`` / ``carry=`` protocol:
    stopped after any V-cycle and continued from its carry, it ends bitwise where it would have."""
    hook = None if pause is None else lambda u_, its, cycles: pause({"stage": "initial", "u": u_, "its": its,
                                                                     "cycles": cycles})
    if carry is None:
        return relax(model, u, phi, tol=tol, pause=hook, **kw)
    return relax(model, carry["u"], phi, tol=tol, rz_ref=reference_residual(model, u, phi),
                 mirror=mirror_members(u, phi), done=(carry["its"], carry["cycles"]), pause=hook, **kw)


# ------------------------------------------------------------------------------------------------
# joint relaxation of (u, phi): the seed crack made consistent with its strain field


def crack_box(phi: torch.Tensor, dx: float, margin: float = 2.0, level: float = 1e-3) -> tuple[int, int, int, int] | None:
    """Node index box ``(j0, j1, i0, i1)`` (half-open) around every node with phi < 1 - level in any member,
    grown by ``margin`` xi and clipped to the grid; None if there is no such node."""
    cracked = (phi < 1.0 - level).any(dim=0)[0]
    if not bool(cracked.any()):
        return None
    jj = cracked.any(dim=1).nonzero()
    ii = cracked.any(dim=0).nonzero()
    m = math.ceil(margin / dx)
    ny, nx = cracked.shape
    return max(0, int(jj[0]) - m), min(ny, int(jj[-1]) + m + 1), max(0, int(ii[0]) - m), min(nx, int(ii[-1]) + m + 1)


def _box_update_mask(box: tuple[int, int, int, int], ny: int, nx: int, device) -> torch.Tensor:
    """Nodes of the box whose phi-rate the box's cells give exactly: its interior and the grid's own edges."""
    j0, j1, i0, i1 = box
    jj = torch.arange(j0, j1, device=device).view(-1, 1)
    ii = torch.arange(i0, i1, device=device).view(1, -1)
    in_j = ((jj > j0) & (jj < j1 - 1)) | (jj == 0) | (jj == ny - 1)
    in_i = ((ii > i0) & (ii < i1 - 1)) | (ii == 0) | (ii == nx - 1)
    return in_j & in_i


def phi_flow(model: Model, u: torch.Tensor, phi: torch.Tensor, cap: torch.Tensor, box: tuple[int, int, int, int],
             h: float, n_steps: int, keep: float = 0.5, active: torch.Tensor | None = None, kernel: bool = True
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """Gradient flow ``dphi/ds = -dU_h/dphi / (2 V)`` of phi at fixed u inside ``box`` for ``n_steps`` steps of
    ``h``, kept in ``[keep phi, cap]`` (and >= 0): phi may heal up to ``cap`` (the seed). Returns the new phi and
    each member's largest change ``[B]``. Nodes outside the box, on its inner edge and of inactive members
    do not change. With ``kernel`` CPU float fields take the steps in the C++ kernel
    (:func:`torchfrac.kernels.cpu_kernel.phase_flow`, equal to round-off) where it is built."""
    j0, j1, i0, i1 = box
    st, ec = model.st, model.ec
    Wc = cell_energy(model, u) if kernel else strain_energy(model, u, need_stress=False)[0]
    P = phi[..., j0:j1, i0:i1]
    P0 = P
    C = cap[..., j0:j1, i0:i1]
    Wb = Wc[..., j0:j1 - 1, i0:i1 - 1] / ec - 1.0
    A2 = 2.0 * model.area[..., j0:j1, i0:i1]
    upd = _box_update_mask(box, model.grid.ny, model.grid.nx, phi.device)
    if active is not None:
        upd = upd & active.view(-1, 1, 1, 1)
    if kernel and cpu_kernel.takes(P, Wb):
        P = cpu_kernel.phase_flow(P, C, Wb, A2, upd, model.grid.dx, h, n_steps, keep)
    else:
        for _ in range(n_steps):
            pc = F.conv2d(P, st.avg)
            rate = (-edge_div(edge_diff(P, st), st) - cell_avg_T(dg_fn(pc) * Wb, st)) / A2
            P = torch.where(upd, torch.minimum(torch.maximum(P + h * rate, keep * P), C), P)
    out = phi.clone()
    out[..., j0:j1, i0:i1] = P
    return out, (P - P0).abs().amax(dim=(1, 2, 3))


def _local_relax(model: Model, u: torch.Tensor, phi: torch.Tensor, box, n_iter: int) -> torch.Tensor:
    """``n_iter`` PCG iterations of u inside ``box`` (its inner edge held, the grid's own edges as in the model)."""
    j0, j1, i0, i1 = box
    _, g_c, _ = cell_weights(model, phi)
    free = model.free[..., j0:j1, i0:i1] * _box_update_mask(box, model.grid.ny, model.grid.nx, u.device)
    lev = Level(i1 - i0, j1 - j0, model.grid.dx, model.grid.dx, model.st, (g_c + model.residual)[..., j0:j1 - 1, i0:i1 - 1],
                free, model.material, model.j_min, model.j_guard)
    uw, _ = cg(lev, u[..., j0:j1, i0:i1], tol=0.0, max_iter=n_iter)
    out = u.clone()
    out[..., j0:j1, i0:i1] = uw
    return out


def relax_joint(model: Model, u: torch.Tensor, phi_seed: torch.Tensor, tol: float = 1e-6, phi_tol: float = 1e-5,
                flow_time: float = 1.0, max_outer: int = 60, sub_flows: int = 10, local_iter: int = 5,
                local_margin: float = 3.0, seed_cycles: int | None = None, pause: Pause | None = None,
                carry: dict | None = None, **kw) -> tuple[torch.Tensor, torch.Tensor, dict]:
    """Static equilibrium of u **and** phi: ``min U_h(u, phi)`` over u and ``0 <= phi <= phi_seed``.

    Staggered, with u always close to equilibrium: u is relaxed first (:func:`relax`); then each outer
    iteration lets phi flow down its energy for ``flow_time`` tau of pseudo-time inside the box around the
    seed crack (:func:`crack_box`, :func:`phi_flow`) in ``sub_flows`` pieces, after each of which u takes
    ``local_iter`` PCG iterations in the box grown by ``local_margin`` xi (the tip's near field follows the
    tip), and ends with one multigrid V-cycle of u on the whole grid (the far field follows the crack).
    A member stops when an outer iteration changed no phi by more than ``phi_tol``; u is then relaxed to
    ``tol`` relative to the residual of the given u. ``seed_cycles`` caps the first relaxation of u (at the seed
    crack) at that many V-cycles: it only has to bring u near equilibrium for the phase flow, and at a seed
    whose soft band the coarse grids see softer than it is it can stall far above ``tol`` (fig4a's ell0/xi =
    1.45 start on 300 x 300 xi: ~5e-5 from its 13th V-cycle to its 300th, docs/notes/full-size-start-relaxation.md);
    the last relaxation of u is not capped. A solution exists only below the threshold load; above
    it phi keeps breaking (the crack grows) and ``converged`` is False after ``max_outer``.
    Returns ``(u, phi, info)``, info with ``outer``, ``phi_change`` (the last outer iteration's largest phi
    change), ``converged``, ``cycles`` (V-cycles in all), ``iterations`` and ``residual`` (the last u
    relaxation's), ``seed_cycles`` and ``seed_residual`` (the first u relaxation's).

    Stopping and going on: ``pause(carry)`` is called after each V-cycle of the first and last u relaxations
    and after each outer iteration, with ``carry`` the relaxation's state there (a dict of tensors, ints and a
    ``stage`` string, ``torch.load(weights_only=True)``-safe); when it returns True the relaxation stops and
    returns with ``stopped`` True in the info. The same call with ``carry=`` that dict goes on from it to
    bitwise the uninterrupted result (tests/test_relax.py).
    """
    dx = model.grid.dx
    h = 0.5 * phi_dt_limit(dx)
    n_flow = max(1, round(flow_time / h / sub_flows))
    mirror = mirror_members(u, phi_seed)
    rz0 = reference_residual(model, u, phi_seed)
    box = crack_box(phi_seed, dx)
    near = crack_box(phi_seed, dx, margin=local_margin + 2.0)
    c = dict(carry) if carry is not None else {"stage": "initial", "u": u, "its": 0, "cycles": 0}

    def relax_u(phi: torch.Tensor, which: torch.Tensor, max_cycles: int | None = None) -> tuple[torch.Tensor, dict]:
        """The stage's u relaxation from its carry ``c``, pausable after each V-cycle."""
        hook = None if pause is None else lambda u_, its, cycles: pause({**c, "u": u_, "its": its, "cycles": cycles})
        return relax(model, c["u"], phi, tol=tol, rz_ref=rz0, mirror=which, done=(c["its"], c["cycles"]), pause=hook,
                     max_cycles=max_cycles, **kw)

    if c["stage"] == "initial":
        u, info = relax_u(phi_seed, mirror, seed_cycles)
        if info.get("stopped"):
            return u, phi_seed, info
        c = {"stage": "outer", "u": u, "phi": phi_seed, "active": torch.ones(u.shape[0], dtype=torch.bool,
             device=u.device), "change": torch.zeros(u.shape[0], dtype=u.dtype, device=u.device), "outer": 0,
             "cycles": info.get("cycles", 0), "seed_cycles": info.get("cycles", 0), "seed_residual": info["residual"]}
    seed = {k: c.get(k) for k in ("seed_cycles", "seed_residual")}  # None: a carry saved before they were kept
    if c["stage"] == "outer":
        u, phi, active, change, outer, cycles = (c[k] for k in ("u", "phi", "active", "change", "outer", "cycles"))
        keep = model.phi_keep
        one_cycle = {**kw, "max_iter": 2 * kw.get("smooth", 5)}
        while box is not None and bool(active.any()) and outer < max_outer:
            outer += 1
            start = phi
            for _ in range(sub_flows):
                phi, _ = phi_flow(model, u, phi, phi_seed, box, h, n_flow, keep=keep, active=active)
                u = torch.where(active.view(-1, 1, 1, 1), _local_relax(model, u, phi, near, local_iter), u)
            u, phi = symmetrize(u, phi, mirror)
            change = (phi - start).abs().amax(dim=(1, 2, 3))
            new, info = relax(model, u, phi, tol=tol, rz_ref=rz0, **one_cycle)
            cycles += info.get("cycles", 0)
            u = torch.where(active.view(-1, 1, 1, 1), new, u)
            active = active & (change >= phi_tol)
            more = bool(active.any()) and outer < max_outer
            if more and pause is not None and pause({"stage": "outer", "u": u, "phi": phi, "active": active,
                                                     "change": change, "outer": outer, "cycles": cycles, **seed}):
                return u, phi, {"outer": outer, "cycles": cycles, "stopped": True}
        c = {"stage": "final", "u": u, "phi": phi, "its": 0, "cycles": 0, "before": cycles, "outer": outer,
             "change": change, "converged": not bool(active.any()), "mirror": mirror_members(u, phi), **seed}
    u, info = relax_u(c["phi"], c["mirror"])
    cycles = c["before"] + info.get("cycles", 0)
    if info.get("stopped"):
        return u, c["phi"], {"outer": c["outer"], "cycles": cycles, "stopped": True}
    return u, c["phi"], {"outer": c["outer"], "phi_change": float(c["change"].max()), "converged": c["converged"],
                         "cycles": cycles, "residual": info["residual"], "iterations": info["iterations"], **seed}
