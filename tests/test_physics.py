"""Physics of the discrete model: wave speeds, energy identity, symmetry, Griffith threshold, batching."""

import numpy as np
import pytest
import torch
from helpers import strip

import torchfrac
from torchfrac.diagnostics import energies, tip_position
from torchfrac.geometry import background_strain
from torchfrac.grid import Grid
from torchfrac.kernels.fast import make_advance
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
    s = make_advance(m, dt, "auto")(s, n)
    prof = s.u[0, component, g.ny // 2]
    w = prof.clamp(min=0) ** 2
    xc = float((w * x).sum() / w.sum())
    return (xc - x0) / (n * dt)


@pytest.mark.parametrize("elasticity", ["neo_hookean", "linear"])
def test_wave_speeds(elasticity):
    """Shear and dilatational pulses run at c_s = beta and c_d = 2 beta, less the lattice's dispersion.

    The second-order stencil's group velocity is c (1 - (k dx)^2 / 8); averaged over the power spectrum of a
    Gaussian of width w (<k^2> = 1/w^2) the centroid of u^2 moves at c (1 - dx^2 / (8 w^2)): -6.1e-4 for
    w = 3 xi, dx = 0.21 xi (measured: -6.10e-4 and -6.01e-4). The bound, 1.5e-4 about it, fails a modulus
    wrong by 0.1 %.
    """
    beta, dx, width = 0.28, 0.21, 3.0
    expected = -(dx**2) / (8 * width**2)
    cs = _pulse_speed(1, elasticity, beta, dx=dx, width=width)
    cd = _pulse_speed(0, elasticity, beta, dx=dx, width=width)
    assert abs(cs / beta - 1 - expected) < 1.5e-4, cs / beta - 1
    assert abs(cd / (2 * beta) - 1 - expected) < 1.5e-4, cd / (2 * beta) - 1


def _rayleigh_ratio(cd_over_cs: float = 2.0) -> float:
    """c_R / c_s: the root in (0, 1) of (2 - x^2)^2 = 4 sqrt(1 - x^2) sqrt(1 - x^2 / (c_d/c_s)^2) (bisection)."""
    def f(x):
        return (2 - x * x) ** 2 - 4 * np.sqrt(1 - x * x) * np.sqrt(1 - x * x / cd_over_cs**2)

    lo, hi = 0.5, 0.999
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(lo) * f(mid) <= 0 else (mid, hi)
    return 0.5 * (lo + hi)


def _surface_wave_speed(elasticity: str, beta=0.28, dx=0.21, w_cells=14, nx=480, ny=140, travel=40.0, dt=0.1):
    """Speed (xi/tau) of a Rayleigh pulse along the free top edge of a block (bottom row held).

    The initial u and velocity are the continuum's exact Rayleigh pulse, a sum of surface modes
    exp(ikx) [A e^{kqy}, B e^{ksy}] (y <= 0 below the surface, q = sqrt(1 - c_R^2/c_d^2),
    s = sqrt(1 - c_R^2/c_s^2), B = -2iqA/(1 + s^2) from the free shear traction) with the zero-mean spectrum
    A(k) = k exp(-(k w)^2/4), moving at c_R. The speed is that of the centroid of u_y^2 on the surface
    (within 4 w of it) from a quarter of the run to its end, after the lattice's mismatch has radiated away.
    """
    xr = _rayleigh_ratio()
    c_r = xr * beta
    g = Grid(nx=nx, ny=ny, dx=dx)
    free = torch.ones(1, 2, ny, nx, dtype=torch.float64)
    free[:, :, 0, :] = 0
    m = make_model(g, [0.1], [beta], elasticity=elasticity, free=free)
    w = w_cells * dx
    x = np.arange(nx) * dx
    y = (np.arange(ny) - (ny - 1)) * dx
    k = 2 * np.pi * np.fft.rfftfreq(nx, dx)[1:]
    q, s_ = np.sqrt(1 - xr**2 / 4), np.sqrt(1 - xr**2)
    A = k * np.exp(-((k * w) ** 2) / 4) * np.exp(-1j * k * 0.25 * g.W)
    B = -2j * q * A / (1 + s_**2)
    ex = np.exp(np.outer(1j * k, x))
    eq, es = np.exp(np.outer(k * q, y)), np.exp(np.outer(k * s_, y))
    ux = np.einsum("k,ky,kx->yx", 1j * k * A, eq, ex) + np.einsum("k,ky,kx->yx", k * s_ * B, es, ex)
    uy = np.einsum("k,ky,kx->yx", k * q * A, eq, ex) + np.einsum("k,ky,kx->yx", -1j * k * B, es, ex)
    u = np.stack([ux, uy])
    dudx = np.stack([np.einsum("k,ky,kx->yx", 1j * k * a, e, ex) + np.einsum("k,ky,kx->yx", 1j * k * b, f, ex)
                     for a, e, b, f in ((1j * k * A, eq, k * s_ * B, es), (k * q * A, eq, -1j * k * B, es))])
    vel = (-c_r * dudx).real  # a pulse moving at c_R: du/dt = -c_R du/dx
    scale = 1e-4 / np.abs(u.real).max()
    uu = torch.from_numpy(u.real * scale)[None]
    phi = torch.ones(1, 1, ny, nx, dtype=torch.float64)
    M = nodal_mass(m, cell_weights(m, phi)[1])
    st = init_fn(m, uu * free, M * torch.from_numpy(vel * scale)[None] * free, phi)
    n = round(travel / c_r / dt)
    adv = make_advance(m, dt, "auto")
    xx = torch.from_numpy(x)

    def centroid(prof):
        e = prof**2
        xc = float((e * xx).sum() / e.sum())
        for _ in range(3):
            win = ((xx - xc).abs() < 4 * w).double()
            xc = float((e * win * xx).sum() / (e * win).sum())
        return xc

    st = adv(st, n // 4)
    x0 = centroid(st.u[0, 1, -1])
    st = adv(st, n - n // 4)
    return (centroid(st.u[0, 1, -1]) - x0) / ((n - n // 4) * dt), c_r


def test_rayleigh_ratio_matches_the_reference():
    assert abs(_rayleigh_ratio() - 0.9325) < 5e-5


def test_surface_wave_runs_at_the_rayleigh_speed(elasticity="linear"):
    """A well-resolved Rayleigh pulse (w = 14 dx) along a free edge runs at c_R = 0.9325 c_s within 0.3 %.

    Measured (Xeon, float64, linear; the neo-Hookean law at this amplitude gives the same digits): +0.55 %,
    +0.21 %, -0.02 % at w = 10, 14, 20 dx: the lattice's free edge makes the surface wave slightly fast, less
    so as (dx/w)^2 falls. A Poisson ratio off by 0.01 moves c_R by 0.2 %.
    """
    c, c_r = _surface_wave_speed(elasticity)
    assert abs(c / c_r - 1) < 3e-3, c / c_r - 1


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


@pytest.mark.heavy
def test_griffith_threshold_within_ten_percent():
    """The griffith preset as a user runs it (preload start, stretch ramp, H = 12.6 xi), at G0/Gamma0 = 0.96
    and 1.05: arrested below, at the end of the strip above. scripts/studies/griffith_threshold.py puts the discrete
    model's threshold in [1.000, 1.008] here (docs/notes/griffith-threshold.md)."""
    from torchfrac.recording import ARRESTED, REACHED_END
    from torchfrac.simulation import Simulation

    cfg = torchfrac.compose(["experiment=griffith", "load.G0_over_Gamma0=[0.96,1.05]", "time.t_end=150",
                             "output.progress=false", "output.plot=false"])
    ds = Simulation.from_config(cfg).run()
    assert list(ds.final_status.values) == [ARRESTED, REACHED_END], ds.final_status.values
    x = ds.tip_x.values
    assert np.nanmax(x[0]) - x[0, 0] < 1.0  # only the seed tip's profile settles


@pytest.mark.heavy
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


def window_speed(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Mean tip speed (xi/tau) over every ``window`` tau of the path x(t): the lattice's sub-cell jitter of the
    tip (a period of dx/v, aliased by the sampling) averages out over many cells."""
    k = max(1, round(window / float(t[1] - t[0])))
    return (x[k:] - x[:-k]) / (t[k:] - t[:-k])


@pytest.mark.heavy
def test_linear_elastic_crack_stays_below_the_rayleigh_speed():
    """The linear-elastic control's crack accelerates towards c_R = 0.9325 c_s and not past it by more than 2 %.

    H = 20.37 xi, G0/Gamma0 = 1.5: the background energy density is 0.21 e_c; measured here 0.959 c_R
    (largest 20 tau mean; 0.984 c_R for the largest sampled speed). In smaller strips the background is
    closer to breaking and the tip outruns c_R (released starts, 20 tau means: +13.6 % at H = 10.08 xi,
    G0/Gamma0 = 2; +3.6 % at H = 20.37 xi, G0/Gamma0 = 2; docs/notes/rayleigh-and-lefm-control.md).
    """
    from torchfrac.output.plot import RAYLEIGH_SPEED
    from torchfrac.simulation import REACHED_END, Simulation

    cfg = torchfrac.compose(["geometry.H=20.37", "geometry.W=50.19", "geometry.crack_tip=0.15",
                             "load.G0_over_Gamma0=1.5", "material=linear", "init=relaxed", "time.t_end=300",
                             "output.interval=1", "output.progress=false", "output.plot=false"])
    ds = Simulation.from_config(cfg).run()
    assert int(ds.final_status.values[0]) == REACHED_END
    v = window_speed(ds.time.values, ds.tip_x.values[0], 20.0) / float(cfg.material.beta)
    assert np.nanmax(v) > 0.9 * RAYLEIGH_SPEED, np.nanmax(v)  # it got close
    assert np.nanmax(v) < 1.02 * RAYLEIGH_SPEED, np.nanmax(v) / RAYLEIGH_SPEED
