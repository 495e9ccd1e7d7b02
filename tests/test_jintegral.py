"""The J-integral (torchfrac.diagnostics.jintegral): at rest it is the static energy release rate, independent of
the contour; on a moving crack it is the energy flowing to the tip."""

import numpy as np
import pytest
import torch
from helpers import strip

import torchfrac
from torchfrac.diagnostics import tip_position
from torchfrac.diagnostics.jintegral import G_on_rectangles, contour_parts, energy_release_rate
from torchfrac.geometry import GAMMA0_OVER_ECXI
from torchfrac.grid import edge_diff
from torchfrac.model import cell_weights, elastic_energy
from torchfrac.simulation import Simulation
from torchfrac.state import State


def _static_J(m, u, phi, L, h):
    tx, ty = tip_position(phi, m.grid.dx, -m.grid.H / 2)
    s = State(u=u, p=torch.zeros_like(u), phi=phi, force=u, rate=phi, strain=phi, dissipated=tx)
    parts = {k: v.numpy() for k, v in contour_parts(m, s, tx, ty, L, h).items()}
    zero = np.zeros(u.shape[0])
    G, G_steady = energy_release_rate(parts, zero, zero)
    assert np.isnan(G).all()  # J/v is 0/0 at rest
    return G_steady / GAMMA0_OVER_ECXI


def test_J_at_rest_is_the_static_energy_release_rate_and_does_not_depend_on_the_contour():
    """Seed cracks of lengths a and a + 10 dx, u relaxed with phi held: -dU/da (fixed grips) from the two elastic
    energies equals the steady-state J at rest (Rice's J) on every contour outside the tip's zone. (Both are
    0.88 G0 here, not G0: the broken band of the discrete crack keeps some elastic energy, docs/numerics.md.)"""
    out = []
    for k in (0, 10):
        m, s, grid = strip(H=20.37, W=60.06, G=0.5, tip=(30.03 + k * 0.21) / 60.06, relax_tol=1e-9)
        out.append((float(elastic_energy(m, s.u, s.phi)[0]), s.u, s.phi))
    dUda = -(out[1][0] - out[0][0]) / (10 * grid.dx) / GAMMA0_OVER_ECXI
    Js = [float(_static_J(m, out[0][1], out[0][2], L, L)[0]) for L in (2.0, 4.0, 6.0)]
    assert all(abs(J / dUda - 1) < 2e-3 for J in Js), (dUda, Js)
    assert 0.8 < dUda / 0.5 < 0.95


@pytest.mark.slow
def test_J_on_a_moving_crack_is_the_energy_flowing_to_the_tip():
    """Treadmill, H = 20.4 xi, G0/Gamma0 = 1.1 (v ~ 0.75 c_s after 400 tau): over the second half of the run G with
    contours of half size 2.5 and 5 xi agrees with the energy the tip takes, dD/dx + Gamma_s (the dissipation per
    unit crack advance plus the surface energy per unit length left in the wake), within 3 %, and the two contours
    within 3 % (measured 0.8 %, 1.3 %, 2.0 %; docs/notes/j-integral-checks.md)."""
    runs = []
    for L in (2.5, 5.0):
        cfg = torchfrac.compose(["output.progress=false", "output.checkpoint_interval=null", "geometry=treadmill",
                                 "geometry.H=20.37", "geometry.W=81.9", "load.G0_over_Gamma0=1.1", "time.t_end=400",
                                 f"diagnostics.J_half_length={L}", f"diagnostics.J_half_height={L}"])
        sim = Simulation.from_config(cfg)
        runs.append((sim.run(), sim))
    ds, sim = runs[0]
    n = ds.sizes["time"] // 2
    x, D = ds.tip_x.values[0], ds.dissipated_energy.values[0]
    E = edge_diff(sim.state.phi, sim.model.st)
    g_c = cell_weights(sim.model, sim.state.phi)[1]
    dens = 0.5 * (E * E).sum(dim=1, keepdim=True) + (1.0 - g_c)
    wake = int(0.25 * sim.grid.W / sim.grid.dx)
    gamma_s = float(dens[0, 0, :, wake].sum()) * sim.grid.dx / GAMMA0_OVER_ECXI
    tip = (D[-1] - D[n]) / (x[-1] - x[n]) / GAMMA0_OVER_ECXI + gamma_s
    G = [float(np.nanmean(d.G.values[0, n:])) for d, _ in runs]
    assert all(abs(g / tip - 1) < 0.03 for g in G), (G, tip)
    assert abs(G[1] / G[0] - 1) < 0.03, G


@pytest.mark.slow
def test_G_of_a_steady_treadmill_crack_is_G0():
    """(slow: about 6 min on one thread) Energy balance of a strip: a crack running steadily through an
    H = 20.4 xi treadmill at G0/Gamma0 = 1.4 (ell0/xi = 0.29, noise 1e-3; v ~ 0.93 c_s from t ~ 200 tau, but J
    settles only after t ~ 600 tau, 7 H of travel) reads, averaged over t = 600-800 tau, G = G0 within 3 % on
    rectangles that enclose the dissipation zone, and within 2 % of itself when the rectangle's length, or
    both its sizes, are doubled (docs/notes/j-integral-checks.md, docs/notes/energy-budget-small-treadmills.md)."""
    cfg = torchfrac.compose(["output.progress=false", "output.checkpoint_interval=null", "geometry=treadmill",
                             "noise=quenched", "geometry.H=20.37", "geometry.W=80.01", "geometry.end_margin=8.0",
                             "load.G0_over_Gamma0=1.4", "material.ell0_over_xi=0.29", "time.t_end=800"])
    sim = Simulation.from_config(cfg)
    rects = [(12.0, 4.07), (24.0, 4.07), (12.0, 8.15), (24.0, 8.15)]
    Gs = []
    for t in range(610, 801, 10):  # the run in segments: the treadmill shifts and absorbs as in one run
        sim.run(t_end=t - 1)
        tx0, ty0 = sim.tip()
        sim.run(t_end=t)
        tx1, ty1 = sim.tip()
        vx, vy = tx1 - tx0, ty1 - ty0  # xi/tau over the last 1 tau
        Gs.append(G_on_rectangles(sim.model, sim.state, tx1 - sim.window_offset, ty1, vx, vy, rects)[:, 0])
    G = np.mean(Gs, axis=0) / GAMMA0_OVER_ECXI
    print("G (Gamma_0) on", rects, ":", G, "+-", np.std(Gs, axis=0) / GAMMA0_OVER_ECXI)
    assert np.all(np.abs(G / 1.4 - 1) < 0.03), G
    assert abs(G[1] / G[0] - 1) < 0.02 and abs(G[3] / G[2] - 1) < 0.02, G
    assert abs(G[3] / G[0] - 1) < 0.02, G
