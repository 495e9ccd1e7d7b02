"""Physics of the discrete model: wave speeds, energy identity, symmetry, Griffith threshold, batching."""

import numpy as np
import pytest
import torch
from helpers import strip

from torchfrac.diagnostics import energies, tip_position
from torchfrac.geometry import background_strain
from torchfrac.grid import Grid
from torchfrac.model import cell_weights, make_model, nodal_mass
from torchfrac.stepper import advance, init_fn, step_fn


def _pulse_speed(component: int, elasticity: str, beta=0.28, dx=0.21, width=3.0, travel_time=30.0, dt=0.05):
    """Speed (xi/tau) of a right-moving Gaussian plane wave in intact material.

    component 1 (u_y(x)) is a shear wave, component 0 (u_x(x)) a dilatational one. Top and bottom rows are
    rollers holding the other component, so the plane wave is an exact solution of the strip.
    """
    g = Grid(nx=401, ny=5, dx=dx)
    free = torch.ones(1, 2, g.ny, g.nx, dtype=torch.float64)
    free[:, 1 - component, 0, :] = 0
    free[:, 1 - component, -1, :] = 0
    free[:, 0, :, 0] = free[:, 0, :, -1] = 0
    m = make_model(g, [0.1], [beta], elasticity=elasticity, free=free)
    x, _ = g.coords()
    c0 = beta * (1.0 if component == 1 else 2.0)
    x0 = 0.3 * g.W
    amp = 1e-4
    shape = amp * torch.exp(-(((x - x0) / width) ** 2))
    slope = -2 * (x - x0) / width**2 * shape
    u = torch.zeros(1, 2, g.ny, g.nx, dtype=torch.float64)
    u[:, component] = shape
    phi = torch.ones(1, 1, g.ny, g.nx, dtype=torch.float64)
    M = nodal_mass(m, cell_weights(m, phi)[1])
    v = torch.zeros_like(u)
    v[:, component] = -c0 * slope
    s = init_fn(m, u, M * v * free, phi)
    n = round(travel_time / dt)
    s = advance(m, s, dt, n)
    prof = s.u[0, component, g.ny // 2]
    w = prof.clamp(min=0) ** 2
    xc = float((w * x).sum() / w.sum())
    return (xc - x0) / (n * dt)


@pytest.mark.parametrize("elasticity", ["neo_hookean", "linear"])
def test_wave_speeds(elasticity):
    beta = 0.28
    cs = _pulse_speed(1, elasticity, beta)
    cd = _pulse_speed(0, elasticity, beta)
    assert abs(cs / beta - 1) < 0.01, cs / beta
    assert abs(cd / beta - 2) < 0.02, cd / beta


def test_background_strain_matches_paper_loads():
    assert abs(background_strain(2.6, 0.29, 300.0) - 0.0361) < 5e-5
    assert abs(background_strain(3.0, 1.45, 300.0) - 0.0888) < 5e-5


def test_energy_identity_second_order():
    """T + U + int 2D dt = const while a crack propagates; the error falls ~4x when dt halves."""
    errs, diss = [], []
    for dt in (0.01, 0.005):
        m, s, g = strip(H=8.4, W=16.8, G=2.0)
        x0 = float(tip_position(s.phi, g.dx, -g.H / 2)[0][0])
        E0 = energies(m, s)["total_energy"]
        worst = 0.0
        for _ in range(6):
            s = advance(m, s, dt, round(1.0 / dt))
            worst = max(worst, float((energies(m, s)["total_energy"] - E0).abs().max()))
        errs.append(worst)
        diss.append(float(s.dissipated[0]))
        assert float(tip_position(s.phi, g.dx, -g.H / 2)[0][0]) > x0 + 1.0  # the crack did propagate
    order = np.log2(errs[0] / errs[1])
    assert order > 1.7, (errs, order)
    assert errs[1] < 0.02 * diss[1], (errs, diss)


def test_mirror_symmetry_without_noise():
    m, s, g = strip(H=8.4, W=16.8, G=2.0)
    s = advance(m, s, 0.01, 500)
    assert torch.equal(s.phi, s.phi.flip(-2)) or (s.phi - s.phi.flip(-2)).abs().max() < 1e-12
    assert (s.u[:, 0] - s.u[:, 0].flip(-2)).abs().max() < 1e-12
    assert (s.u[:, 1] + s.u[:, 1].flip(-2)).abs().max() < 1e-12
    tx, ty = tip_position(s.phi, g.dx, -g.H / 2)
    assert tx[0] > 0.5 * g.W + 1.0 and abs(float(ty[0])) < 1e-12


def test_griffith_threshold():
    """A crack in a strip stays put at G0/Gamma0 = 0.8 and runs at 1.5 (one batch)."""
    m, s, g = strip(H=12.6, W=25.2, G=[0.8, 1.5])
    x0 = tip_position(s.phi, g.dx, -g.H / 2)[0]
    s = advance(m, s, 0.01, 2000)
    x1 = tip_position(s.phi, g.dx, -g.H / 2)[0]
    s = advance(m, s, 0.01, 1000)
    x2 = tip_position(s.phi, g.dx, -g.H / 2)[0]
    assert float(x2[0] - x0[0]) < 1.0, (x0, x1, x2)  # only the seed tip's profile settles
    assert float(x2[0] - x1[0]) < 0.05  # and then it is arrested
    assert float(x2[1] - x0[1]) > 3.0, (x0, x2)  # runs
    assert float(x2[1] - x1[1]) > 1.0


def test_batch_equals_single_runs_and_float32_tracks_float64():
    loads = [1.5, 2.0, 2.6]
    mb, sb, g = strip(H=8.4, W=16.8, G=loads)
    sb = advance(mb, sb, 0.01, 300)
    for i, G in enumerate(loads):
        m1, s1, _ = strip(H=8.4, W=16.8, G=G)
        s1 = advance(m1, s1, 0.01, 300)
        assert torch.allclose(s1.u[0], sb.u[i], rtol=0, atol=1e-12)
        assert torch.allclose(s1.phi[0], sb.phi[i], rtol=0, atol=1e-12)
    m32, s32, _ = strip(H=8.4, W=16.8, G=loads, dtype=torch.float32)
    s32 = advance(m32, s32, 0.01, 300)
    t64 = tip_position(sb.phi, g.dx, -g.H / 2)[0]
    t32 = tip_position(s32.phi, g.dx, -g.H / 2)[0].double()
    assert (t64 - t32).abs().max() < 0.02, (t64, t32)
    assert (sb.u - s32.u.double()).abs().max() < 1e-3


def test_step_is_pure():
    m, s, _ = strip(H=8.4, W=16.8, G=2.0)
    u0 = s.u.clone()
    s1 = step_fn(m, s, 0.01)
    s2 = step_fn(m, s, 0.01)
    assert torch.equal(s.u, u0) and torch.equal(s1.u, s2.u) and torch.equal(s1.phi, s2.phi)
