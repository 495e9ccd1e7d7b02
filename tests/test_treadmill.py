"""The treadmill (geometry=treadmill): column shifts, their energy, the material frame, a long strip's v(d)."""

import numpy as np
import pytest
import torch
from helpers import kernels_required

import torchfrac
from torchfrac.diagnostics import tip_position
from torchfrac.geometry import GAMMA0_OVER_ECXI, shift_fields, stretched_u
from torchfrac.geometry.noise import apply_noise
from torchfrac.geometry.treadmill import Treadmill, damp_layers, entering_phi, shift_window, sponge_layers
from torchfrac.materials import uniaxial_energy
from torchfrac.model import cell_weights, nodal_mass, phi_rate, strain_energy
from torchfrac.simulation import Simulation

QUIET = ["output.progress=false", "output.checkpoint_interval=null"]
NARROW = ["geometry.H=10.29", "load.G0_over_Gamma0=1.3", "geometry.end_margin=3"]


def test_shift_moves_each_member_by_its_own_columns_and_fills_from_the_entering_fields():
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(3, 2, 4, 9, generator=gen, dtype=torch.float64)
    enter = torch.rand(3, 2, 4, 9, generator=gen, dtype=torch.float64)
    k = torch.tensor([0, 2, 5])
    out = shift_fields({"x": x}, k, {"x": enter})["x"]
    assert torch.equal(out[0], x[0])
    assert torch.equal(out[1, ..., :7], x[1, ..., 2:]) and torch.equal(out[1, ..., 7:], enter[1, ..., 7:])
    assert torch.equal(out[2, ..., :4], x[2, ..., 5:]) and torch.equal(out[2, ..., 4:], enter[2, ..., 4:])


def test_the_window_maths_enters_noisy_intact_material_and_leaves_unshifted_members_alone():
    """geometry.treadmill's functions on their own: the entering columns carry each member's quenched noise at
    their material columns; a member with k = 0 keeps its state bitwise, one with k > 0 has the entering material
    at rest and at the background strain; no sponge block damps nothing."""
    sim = Simulation.from_config(torchfrac.compose([*QUIET, "geometry=treadmill", "geometry.H=4.41", "geometry.W=8.4",
                                                    "geometry.end_margin=1", "init=released", "dtype=float64",
                                                    "load.G0_over_Gamma0=[1.5,2.0]", "noise.amplitude=0.01"]))
    grid, s = sim.grid, sim.state
    k, cols = np.array([0, 3]), np.array([5, 7])
    phi = entering_phi(grid, k, cols, 0.01, [3, 4])
    assert (phi[0] == 1).all() and (phi[1, :, : grid.nx - 3] == 1).all()
    noise = apply_noise(np.ones((grid.ny, 3)), 0.01, 4, first_column=7 + grid.nx)
    assert np.array_equal(phi[1, :, grid.nx - 3:], noise)
    new = shift_window(sim.model, s, k, cols, sim.eps_applied, 0.01, [3, 4])
    for f in ("u", "p", "phi", "force", "rate", "strain", "dissipated"):
        assert torch.equal(getattr(new, f)[0], getattr(s, f)[0]), f
    assert torch.equal(new.phi[1, 0, :, -3:], torch.from_numpy(phi[1, :, -3:]))
    assert (new.p[1, ..., -3:] == 0).all() and torch.equal(new.u[1, ..., :-3], s.u[1, ..., 3:])
    assert torch.allclose(new.u[1, ..., -3:], stretched_u(grid, torch.tensor(sim.eps_applied))[1, ..., -3:])
    same, removed = damp_layers(sim.model, s, [], 1.0)
    assert torch.equal(same.p, s.p) and torch.equal(same.rate, s.rate) and (removed == 0).all()
    blocks = sponge_layers(sim.geometry, grid, sim.beta, sim.dtype, sim.device)
    assert [b[:4] for b in blocks] == sim.geometry.sponge_blocks(sim.geometry.sponge_rate(grid, sim.beta))


def _cell_energy(m, s):
    """Per-cell T + U (e_c xi^2) ``[ny-1, nx-1]`` of member 0: elastic + surface energy of the cell and a quarter of
    the kinetic energy of each of its corner nodes (their mass is lumped from the cells)."""
    from torchfrac.grid import cell_avg, edge_diff

    _, g_c, _ = cell_weights(m, s.phi)
    Wc, _ = strain_energy(m, s.u, need_stress=False)
    E = edge_diff(s.phi, m.st)
    dx2 = m.grid.dx ** 2
    el = dx2 * (g_c + m.residual) * Wc / m.ec
    surf = dx2 * (0.5 * (E * E).sum(dim=1, keepdim=True) + (1.0 - g_c))
    M = nodal_mass(m, g_c)
    v2 = ((s.p / M) ** 2).sum(dim=1, keepdim=True)
    kin = dx2 * (g_c + m.residual) * cell_avg(v2, m.st) / (2.0 * m.ec * m.beta**2)
    return (el + surf + kin)[0, 0]


def test_a_shift_brings_in_only_the_stretched_material_and_drops_the_wake():
    """The energy a shift adds is the energy of the entering cells (intact, stretched, at rest: (1 + eta) W(eps) dx^2
    per cell) minus that of the dropped cells; the cells that stay keep their energy, apart from the new left edge
    (whose x-momentum is held: 1e-4 of the entering energy here)."""
    sim = Simulation.from_config(torchfrac.compose([*QUIET, *NARROW, "geometry=treadmill", "geometry.W=41.16",
                                                    "dtype=float64", "time.t_end=30"]))
    sim.run()
    m, s0 = sim.model, sim.state
    before = _cell_energy(m, s0)
    win = sim.geometry.window_x(sim.grid)
    k = 4
    e_tm, cols = float(sim.treadmill_energy[0]), int(sim.window_columns[0])
    e = sim.energies()
    sim._shift(np.array([win + (k + 0.5) * sim.grid.dx]), e["kinetic_energy"] + e["potential_energy"])
    assert cols > 0 and int(sim.window_columns[0]) == cols + k
    added = float(sim.treadmill_energy[0]) - e_tm
    W0 = uniaxial_energy(float(sim.eps_applied[0]), "neo_hookean") / float(m.ec[0, 0, 0, 0])
    entering = k * (sim.grid.ny - 1) * sim.grid.dx**2 * (1.0 + m.residual) * W0
    dropped = float(before[:, :k].sum())
    assert abs(added - (entering - dropped)) < 2e-4 * entering, (added, entering, dropped)
    after = _cell_energy(m, sim.state)
    assert torch.allclose(after[:, 1:-k], before[:, k + 1:], rtol=1e-10, atol=1e-14)  # the rest moved unchanged
    assert torch.equal(sim.state.u[0, 0, :, 0], s0.u[0, 0, :, k])  # the edge keeps its lateral position
    assert torch.equal(sim.state.p[0, 0, :, 0], torch.zeros_like(sim.state.p[0, 0, :, 0]))  # and is held there
    assert torch.equal(sim.state.phi[0, 0, :, -k:], torch.ones_like(sim.state.phi[0, 0, :, -k:]))
    # the right edge is a grip at the background state: the run kept it there, so entering columns meet no kink
    bg = stretched_u(sim.grid, torch.tensor(sim.eps_applied, dtype=torch.float64))
    assert torch.allclose(s0.u[..., -1], bg[..., -1], rtol=0, atol=1e-12)


def _binned_speed(ds, edges):
    """Mean speed (c_s) over bins of the propagation distance d (xi): distance over time."""
    d, t = ds.d.values[0], ds.time.values
    tt = np.interp(edges, d, t)
    return np.diff(edges) / np.diff(tt) / float(ds.beta.values[0])


@pytest.mark.slow
def test_treadmill_matches_a_long_strip():
    """(slow: a validation of the treadmill, 50 s; the default suite keeps the shift's energy accounting, its step
    paths and its bitwise resume) H = 10.3 xi, G0/Gamma0 = 1.3: a treadmill of W = 4 H and a strip long enough for the same path give the same
    v(d) (2.5 xi bins) within 1 % over d = 5..42.5 xi; the tip stays at the window point while tip_x grows."""
    common = [*QUIET, *NARROW, "time.t_end=170", "init=relaxed"]  # the same start in both (the preload's relaxation
    # near the threshold would be 60 % of this test's time)
    tread = Simulation.from_config(torchfrac.compose([*common, "geometry=treadmill", "geometry.W=41.16",
                                                      "output.snapshot_times=[150]"])).run()
    seed = 0.5 * 41.16
    plain = Simulation.from_config(torchfrac.compose([*common, "geometry.W=74.34", f"geometry.crack_tip={seed / 74.34}"])
                                   ).run()
    edges = np.arange(5.0, 42.51, 2.5)
    vt, vp = _binned_speed(tread, edges), _binned_speed(plain, edges)
    assert np.abs(vt / vp - 1).max() < 0.01, np.round(vt / vp - 1, 4)
    off = tread.window_offset.values[0]
    win_x = tread.tip_x.values[0] - off
    assert off[-1] > 35 and tread.tip_x.values[0, -1] > 35 + seed
    assert (np.abs(win_x[20:] - seed) < 1.5).all()  # the tip is kept near tip_window W
    # a snapshot's window offset maps its window to the material frame: its tip is the series' tip_x
    i = int(np.argmin(np.abs(tread.time.values - 150)))
    snap_off = float(tread.snapshot_window_offset.values[0, 0])
    assert np.allclose(tread.x_material.values[0, 0], tread.x.values + snap_off)
    phi = torch.from_numpy(tread.phi.values[0, 0][None, None].astype(np.float64))
    x_snap = float(tip_position(phi, 0.21, float(tread.y.values[0]))[0][0]) + snap_off
    assert abs(x_snap - float(tread.tip_x.values[0, i])) < 1e-4, (x_snap, float(tread.tip_x.values[0, i]))
    # the balance from the first output on: in the first interval the relaxed start's seed tip collapses, which
    # costs the start (not the treadmill) 3e-4 of the energy (tests/test_start.py)
    bal = (tread.total_energy - tread.ramp_work - tread.treadmill_energy).values[0, 1:]
    assert np.abs(bal - bal[0]).max() < 2e-4 * abs(bal[0]), np.abs(bal - bal[0]).max()


@pytest.mark.slow
def test_a_treadmill_crack_runs_ten_windows():
    """(slow: a validation, 25 s) A crack runs through ten window lengths, its J-integral read along the way."""
    ds = Simulation.from_config(torchfrac.compose([*QUIET, *NARROW, "geometry=treadmill", "geometry.W=10.29",
                                                   "time.t_end=500"])).run()
    travelled = float(ds.tip_x.values[0, -1] - ds.tip_x.values[0, 0])
    assert travelled > 10 * 10.29, travelled
    assert int(ds.final_status.values[0]) == 0 and np.isfinite(ds.G.values[0, 10:]).any()
    assert float(ds.G_steady.values[0, -50:].mean()) * GAMMA0_OVER_ECXI > 0


def test_the_sponge_blocks_cover_the_damped_columns_and_the_nodes_their_rate_reaches():
    rate = np.zeros((2, 40))
    rate[0, :5] = 1.0
    rate[1, 30:] = 2.0
    rate[0, 33] = 0.5  # a member's layer may be narrower: the blocks are the union over members
    assert Treadmill.sponge_blocks(rate) == [(0, 9, 0, 6), (26, 40, 29, 40)]
    assert Treadmill.sponge_blocks(rate[:, :20] * 0) == []
    assert Treadmill.sponge_blocks(np.ones((1, 12))) == [(0, 12, 0, 12)]
    near = np.zeros((1, 40))
    near[0, [3, 12]] = 1.0  # slices 8 columns apart would overlap: one block
    assert Treadmill.sponge_blocks(near) == [(0, 17, 2, 14)]


def _whole_field_absorb(m, s, gamma, dt_block):
    """The end layers' damping recomputed on the whole field: the momentum damped, the phi-rate of the new
    momentum at every node, the kinetic energy removed (e_c xi^2, [B])."""
    f = torch.exp(-gamma * dt_block)
    _, g_c, dg_c = cell_weights(m, s.phi)
    M = nodal_mass(m, g_c)
    ke = (s.p * s.p).sum(dim=1, keepdim=True) / M
    removed = ((1.0 - f * f) * ke).sum(dim=(1, 2, 3)) / (2.0 * m.ec.view(-1) * m.beta.view(-1) ** 2)
    p = s.p * f
    return p, phi_rate(m, s.phi, p / M, s.strain, dg_c), removed


def test_the_sponge_damps_only_its_columns_and_matches_the_whole_field_recomputation():
    """The absorb works on column slices around the end layers: there it gives the whole field's momentum and
    phi-rate (float64 round-off), everywhere else it leaves the state as the step left it, and it removes the
    same kinetic energy. Two members with different beta (so different damping rates), a running crack."""
    sim = Simulation.from_config(torchfrac.compose([*QUIET, *NARROW, "geometry=treadmill", "geometry.W=41.16",
                                                    "dtype=float64", "time.t_end=12", "material.beta=[0.28,0.4]"]))
    sim.run()
    m, s = sim.model, sim.state
    gamma = torch.as_tensor(sim.geometry.sponge_rate(sim.grid, sim.beta)).view(2, 1, 1, -1)
    n = 50
    p_ref, rate_ref, removed_ref = _whole_field_absorb(m, s, gamma, n * sim.dt)
    e_tm = sim.treadmill_energy.copy()
    sim._absorb(n)
    new = sim.state
    blocks = sim.geometry.sponge_blocks(sim.geometry.sponge_rate(sim.grid, sim.beta))
    assert len(blocks) == 2 and blocks[0][0] == 0 and blocks[1][1] == sim.grid.nx
    touched = torch.zeros(sim.grid.nx, dtype=torch.bool)
    for _, _, w0, w1 in blocks:
        touched[w0:w1] = True
    assert float(s.p[..., touched].abs().max()) > 1e-4  # the layers hold momentum to damp
    assert torch.equal(new.p, p_ref)
    scale = float(rate_ref.abs().max())
    assert torch.allclose(new.rate[..., touched], rate_ref[..., touched], rtol=0, atol=1e-12 * scale)
    assert torch.equal(new.rate[..., ~touched], s.rate[..., ~touched])  # the step's own rate, untouched
    # ... which is what the whole field's recomputation gives there (the momentum did not change)
    assert torch.allclose(s.rate[..., ~touched], rate_ref[..., ~touched], rtol=0, atol=1e-9 * scale)
    for f in ("u", "phi", "force", "strain", "dissipated"):
        assert torch.equal(getattr(new, f), getattr(s, f)), f
    removed = e_tm - sim.treadmill_energy
    assert removed.min() > 0 and np.allclose(removed, removed_ref.numpy(), rtol=1e-12, atol=0)


@pytest.mark.heavy
def test_treadmill_runs_the_same_on_every_cpu_step_path(tmp_path):
    """The shift is a tensor operation between step blocks: eager and fused C++ steps shift alike (float64).
    Both start from one initial state (the fused run resumes the eager run's t = 0 checkpoint)."""
    cfg = [*QUIET, *NARROW, "geometry=treadmill", "geometry.W=20.37", "time.t_end=18", "dtype=float64", "init=relaxed"]
    first = Simulation.from_config(torchfrac.compose([*cfg, "solver.compile=false"]))
    start = first.save_checkpoint(tmp_path / "start.pt")
    eager = first.run()
    fast = Simulation.from_config(torchfrac.compose([*cfg, "solver.compile=auto", f"resume={start}"]))
    assert fast._stepper().path == "fused" or not kernels_required()
    fast = fast.run()
    assert np.array_equal(eager.window_offset.values, fast.window_offset.values)
    assert eager.window_offset.values[0, -1] > 1.0
    assert np.allclose(eager.tip_x.values, fast.tip_x.values, rtol=0, atol=1e-8)
