"""The discrete model: forces and phi-rates are exact gradients of one energy; no spurious zero modes."""

import pytest
import torch

from torchfrac.grid import Grid, Stencils, cell_avg, cell_avg_T, edge_diff, edge_div
from torchfrac.model import (
    cell_weights,
    elastic_force,
    kinetic_energy,
    kinetic_energy_v,
    make_model,
    nodal_mass,
    phi_rate,
    potential_energy,
)

GRID = Grid(nx=11, ny=9, dx=0.21)


def _random_state(B=3):
    u = 0.08 * torch.randn(B, 2, GRID.ny, GRID.nx, dtype=torch.float64)
    phi = torch.rand(B, 1, GRID.ny, GRID.nx, dtype=torch.float64)
    v = torch.randn(B, 2, GRID.ny, GRID.nx, dtype=torch.float64)
    return u, phi, v


@pytest.mark.parametrize("elasticity", ["neo_hookean", "linear"])
@pytest.mark.parametrize("mass", ["degraded", "constant"])
@pytest.mark.parametrize("stencil", ["shift", "conv"])
def test_forces_and_phi_rate_are_gradients_of_the_energy(elasticity, mass, stencil):
    m = make_model(GRID, [0.1, 0.3, 0.05], [0.28, 0.5, 1.0], elasticity=elasticity, mass=mass, stencil=stencil)
    u, phi, v = _random_state()
    u.requires_grad_(True)
    phi.requires_grad_(True)
    dU_du, dU_dphi = torch.autograd.grad(potential_energy(m, u, phi).sum(), (u, phi))
    T = kinetic_energy_v(m, v, phi).sum()
    dT_dphi = torch.autograd.grad(T, phi)[0] if T.requires_grad else torch.zeros_like(phi)
    with torch.no_grad():
        _, g_c, dg_c = cell_weights(m, phi)
        f, Wc = elastic_force(m, u, g_c)
        r = phi_rate(m, phi, v, Wc, dg_c)
    ref_f = -m.ec * dU_du
    ref_r = (-dU_dphi + dT_dphi) / (2 * GRID.dx**2 * m.area)
    assert ((f - ref_f).abs().max() / ref_f.abs().max()) < 1e-10
    assert ((r - ref_r).abs().max() / ref_r.abs().max()) < 1e-10


def test_neo_hookean_guard_is_finite_and_C1_through_inversion():
    """Compressed and inverted cells (det F <= 0) keep a finite energy and a continuous force."""
    m = make_model(GRID, [0.1], [0.28])
    phi = torch.ones(1, 1, GRID.ny, GRID.nx, dtype=torch.float64)
    _, y = GRID.coords()
    for squeeze in (-0.7, -0.8, -1.0, -1.2):
        u = torch.zeros(1, 2, GRID.ny, GRID.nx, dtype=torch.float64)
        u[:, 1] = squeeze * y.view(-1, 1)
        U = potential_energy(m, u, phi)
        f, _ = elastic_force(m, u, cell_weights(m, phi)[1])
        assert torch.isfinite(U).all() and torch.isfinite(f).all()
    from torchfrac.materials import inv_j2

    d = torch.tensor([0.2 - 1e-9, 0.2 + 1e-9, 0.1 - 1e-9, 0.1 + 1e-9], dtype=torch.float64)
    h, dh = inv_j2(d, 0.2, 0.1)
    assert abs(h[0] - h[1]) < 1e-6 and abs(dh[0] - dh[1]) < 1e-4
    assert abs(h[2] - h[3]) < 1e-5 and abs(dh[2] - dh[3]) < 1e-4


@pytest.mark.parametrize("elasticity", ["neo_hookean", "linear"])
def test_no_zero_energy_modes_beyond_rigid_motions(elasticity):
    """Hessian of U_h at F = I on a free 6x7 grid: exactly the 3 rigid modes are soft; clamped: none."""
    g = Grid(nx=7, ny=6, dx=0.21)
    m = make_model(g, [0.1], [0.28], elasticity=elasticity, residual=0.0)
    phi = torch.ones(1, 1, g.ny, g.nx, dtype=torch.float64)

    def energy(flat):
        return potential_energy(m, flat.view(1, 2, g.ny, g.nx), phi).sum()

    u0 = torch.zeros(2 * g.ny * g.nx, dtype=torch.float64)
    Hm = torch.autograd.functional.hessian(energy, u0)
    ev = torch.linalg.eigvalsh(Hm)
    scale = ev.max()
    n_zero = int((ev.abs() < 1e-10 * scale).sum())
    assert n_zero == 3, ev[:6]  # two translations + the infinitesimal rotation
    assert ev[3] > 1e-4 * scale
    # the checkerboard (hourglass) mode of one-point quadrature carries energy here
    jj, ii = torch.meshgrid(torch.arange(g.ny), torch.arange(g.nx), indexing="ij")
    cb = ((-1.0) ** (ii + jj)).to(torch.float64)
    for comp in (0, 1):
        mode = torch.zeros(1, 2, g.ny, g.nx, dtype=torch.float64)
        mode[:, comp] = cb
        flat = mode.flatten()
        assert flat @ Hm @ flat > 0.1 * scale
    # with the strip's held rows and roller columns there is no soft mode at all
    from torchfrac.geometry import free_mask

    free = free_mask(g, torch.float64, "cpu").flatten().bool()
    Hf = Hm[free][:, free]
    assert torch.linalg.eigvalsh(Hf).min() > 1e-4 * scale


def test_stencil_pairs_are_exact_transposes_and_backends_agree():
    a = Stencils.build(0.21, torch.float64, "cpu", "conv")
    b = Stencils.build(0.21, torch.float64, "cpu", "shift")
    for c in (1, 2):
        x = torch.randn(2, c, 7, 9, dtype=torch.float64)
        e = torch.randn(2, 4 * c, 6, 8, dtype=torch.float64)
        for st in (a, b):
            lhs = (edge_diff(x, st) * e).sum()
            rhs = (x * edge_div(e, st)).sum()
            assert abs(lhs - rhs) < 1e-12 * abs(lhs).clamp(min=1)
        assert torch.allclose(edge_diff(x, a), edge_diff(x, b), atol=1e-13)
        assert torch.allclose(edge_div(e, a), edge_div(e, b), atol=1e-13)
    x = torch.randn(2, 1, 7, 9, dtype=torch.float64)
    c = torch.randn(2, 1, 6, 8, dtype=torch.float64)
    for st in (a, b):
        assert abs((cell_avg(x, st) * c).sum() - (x * cell_avg_T(c, st)).sum()) < 1e-12
    assert torch.allclose(cell_avg_T(c, a), cell_avg_T(c, b), atol=1e-14)


def test_mass_is_lumped_from_the_stiffness_weights():
    """f = g: stiffness and mass carry the same cell weight, so their ratio (the wave speed) is phi-independent."""
    m = make_model(GRID, [0.1], [0.28])
    phi = torch.full((1, 1, GRID.ny, GRID.nx), 0.3, dtype=torch.float64)
    _, g_c, _ = cell_weights(m, phi)
    M = nodal_mass(m, g_c)
    ref = GRID.dx**2 * (g_c[0, 0, 0, 0] + m.residual)
    assert torch.allclose(M[0, 0, 3:-3, 3:-3], ref.expand(GRID.ny - 6, GRID.nx - 6))
    p = torch.randn(1, 2, GRID.ny, GRID.nx, dtype=torch.float64)
    assert torch.allclose(kinetic_energy(m, p, phi), kinetic_energy_v(m, p / M, phi))


def test_seed_profile_solves_its_ode():
    import numpy as np

    from torchfrac.derived import _profile_slope
    from torchfrac.geometry import crack_profile, profile_distance

    r = np.linspace(0.0, 8.0, 8001)
    phi = crack_profile(r)
    slope = np.gradient(phi, r)
    assert np.abs(slope - _profile_slope(phi))[1:-1].max() < 1e-5
    assert np.abs(profile_distance(phi[:6000]) - r[:6000]).max() < 1e-6
    assert phi[0] == 0.0 and 0.999 < phi[-1] < 1.0
