"""Static relaxation (torchfrac.relax): converges, lowers the energy, keeps every cell uninverted."""

import torch

from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, seed_crack_phi, stretched_u
from torchfrac.grid import edge_diff
from torchfrac.model import _triangle_F, cell_weights, elastic_energy, elastic_force, make_model
from torchfrac.relax import relax


def _cracked(H, W, G, ell0):
    grid = grid_from_lengths(H, W, 0.21)
    eps = [background_strain(g, ell0, grid.H, "neo_hookean") for g in G]
    m = make_model(grid, [ec_over_mu(ell0)] * len(G), [0.28] * len(G), free=free_mask(grid, torch.float64, "cpu"))
    phi = torch.from_numpy(seed_crack_phi(grid, 0.5 * grid.W)).expand(len(G), 1, -1, -1).clone()
    return m, stretched_u(grid, torch.tensor(eps, dtype=torch.float64)), phi, eps


def test_relax_converges_at_large_strain():
    """ell0/xi = 2.9 at G0/Gamma0 = 2 in a short strip: 75 % background strain, a wide-open seed crack.

    The unguarded Newton line search ran away here (residual 3e12, det F = -7e19); with the step cap and
    the energy backtracking it converges, and a batch member at small strain is unaffected by its neighbour.
    """
    m, u0, phi, eps = _cracked(8.4, 16.8, [2.0, 1.2], 2.9)
    assert eps[0] > 0.7
    u, info = relax(m, u0, phi, tol=1e-8)
    assert info["residual"] < 1e-8, info
    F11, F12, F21, F22 = _triangle_F(edge_diff(u, m.st))
    det = F11 * F22 - F12 * F21
    assert torch.isfinite(u).all() and float(det.min()) > 0.5
    e0, e1 = elastic_energy(m, u0, phi), elastic_energy(m, u, phi)
    assert (e1 < e0).all()
    g_c = cell_weights(m, phi)[1]
    f, f0 = elastic_force(m, u, g_c)[0], elastic_force(m, u0, g_c)[0]
    assert float(f.norm()) < 1e-6 * float(f0.norm())


def test_relax_batch_member_matches_solo():
    """Per-member line searches and stopping: a member relaxed in a batch equals its solo relaxation."""
    m, u0, phi, _ = _cracked(8.4, 16.8, [2.0, 1.2], 2.9)
    u, _ = relax(m, u0, phi, tol=1e-8)
    m1, u01, phi1, _ = _cracked(8.4, 16.8, [1.2], 2.9)
    u1, _ = relax(m1, u01, phi1, tol=1e-8)
    assert torch.allclose(u[1:], u1, rtol=0, atol=1e-12)
