"""Static relaxation (torchfrac.relax): converges, lowers the energy, keeps every cell uninverted; multigrid;
the joint (u, phi) relaxation of the preload start."""

import pytest
import torch

from torchfrac.diagnostics import tip_position
from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, seed_crack_phi, stretched_u
from torchfrac.grid import edge_diff
from torchfrac.kernels.fast import make_advance
from torchfrac.model import _triangle_F, cell_weights, elastic_energy, elastic_force, kinetic_energy, make_model
from torchfrac.relax import (
    MIN_LEVELS,
    _prolong,
    _restrict,
    cascade_shapes,
    coarse_level,
    fine_level,
    mirror_members,
    reference_residual,
    relax,
    relax_joint,
    strip_free,
)
from torchfrac.stepper import init_fn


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


def _strip(H, W, G, ell0=0.29, tip=0.3):
    grid = grid_from_lengths(H, W, 0.21)
    m = make_model(grid, [ec_over_mu(ell0)] * len(G), [0.28] * len(G), free=free_mask(grid, torch.float64, "cpu"))
    phi = torch.from_numpy(seed_crack_phi(grid, tip * grid.W)).expand(len(G), 1, -1, -1).clone()
    eps = [background_strain(g, ell0, grid.H) for g in G]
    return m, stretched_u(grid, torch.tensor(eps, dtype=torch.float64)), phi


def test_cascade_halves_the_cells_and_keeps_an_odd_number_across():
    """An odd number of cells across keeps the crack line between node rows, i.e. inside one coarse cell row."""
    shapes = cascade_shapes(191, 98, 16)  # the default strip: 190 x 97 cells
    assert shapes == [(191, 98), (96, 50), (49, 26)]
    assert all((ny - 1) % 2 == 1 for _, ny in shapes)
    assert cascade_shapes(954, 192, 16)[1:] == [(478, 96), (240, 48), (121, 24)]
    assert len(cascade_shapes(81, 41, 16)) < MIN_LEVELS  # a 40-cell strip relaxes on one grid


def test_restriction_is_the_exact_transpose_of_the_prolongation():
    m, u, phi = _strip(13.65, 27.3, [2.6])
    fine = fine_level(m, phi)
    coarse = coarse_level(m, phi, 66, 34, lambda nx, ny: strip_free(nx, ny, u))
    gen = torch.Generator().manual_seed(1)
    x = torch.randn(1, 2, 34, 66, generator=gen, dtype=torch.float64) * coarse.free
    f = torch.randn(1, 2, fine.ny, fine.nx, generator=gen, dtype=torch.float64) * fine.free
    lhs = float((_prolong(x, fine) * f).sum())
    rhs = float((x * _restrict(f, coarse, fine)).sum())
    assert abs(lhs - rhs) < 1e-12 * abs(lhs)


def test_multigrid_reaches_the_single_grid_equilibrium_in_few_cycles():
    """Same minimiser (to the tolerance) as the single-grid PCG; the V-cycle count does not grow with the grid."""
    m, u0, phi = _strip(13.65, 27.3, [2.6])  # 65 cells across: three grids
    ref, info_ref = relax(m, u0, phi, tol=1e-9, multigrid=False, max_iter=20000)
    u, info = relax(m, u0, phi, tol=1e-9)
    assert info["cycles"] > 0 and info["residual"] < 1e-9
    assert float((u - ref).abs().max()) < 1e-6 * float(ref.abs().max())
    assert float((elastic_energy(m, u, phi) - elastic_energy(m, ref, phi)).abs()) < 1e-9 * float(elastic_energy(m, ref, phi))
    m2, u02, phi2 = _strip(27.09, 54.18, [2.6])  # twice the size (129 cells across): four grids
    _, info2 = relax(m2, u02, phi2, tol=1e-6)
    _, info1 = relax(m, u0, phi, tol=1e-6)
    assert info2["cycles"] <= info1["cycles"] + 1, (info1, info2)
    assert info_ref["iterations"] > 10 * info["iterations"] / 2  # and a single grid needs far more work


def test_multigrid_batch_member_matches_solo_and_a_symmetric_state_stays_symmetric():
    m, u0, phi = _strip(13.65, 27.3, [2.0, 2.6])
    u, _ = relax(m, u0, phi, tol=1e-6)
    m1, u01, phi1 = _strip(13.65, 27.3, [2.6])
    u1, _ = relax(m1, u01, phi1, tol=1e-6)
    assert torch.allclose(u[1:], u1, rtol=0, atol=1e-12)
    assert torch.equal(u[:, 0], u[:, 0].flip(-2)) and torch.equal(u[:, 1], -u[:, 1].flip(-2))


def test_preload_is_a_static_equilibrium_of_u_and_phi():
    """Below the threshold the joint relaxation ends where the dynamics does not move: the tip stays within 1e-3 xi
    over 40 tau and the kinetic energy stays at round-off."""
    m, u0, phi0 = _strip(10.29, 20.37, [0.8])
    u, phi, info = relax_joint(m, u0, phi0, tol=1e-7)
    assert info["converged"] and info["outer"] > 0
    assert bool((phi <= phi0).all()) and bool((phi >= 0).all())
    assert torch.equal(phi, phi.flip(-2))
    s = init_fn(m, u, torch.zeros_like(u), phi)
    x0 = float(tip_position(s.phi, m.grid.dx, -m.grid.H / 2)[0][0])
    s = make_advance(m, 0.005, "auto")(s, 8000)
    x1 = float(tip_position(s.phi, m.grid.dx, -m.grid.H / 2)[0][0])
    assert abs(x1 - x0) < 1e-3, (x0, x1)
    assert float(kinetic_energy(m, s.p, s.phi)[0]) < 1e-8


def test_multigrid_of_a_treadmill_holds_its_right_grip_on_every_grid():
    """A treadmill holds u_y of the right column; coarse grids that left it free made the V-cycle a poor
    correction (34 cycles instead of 8 on a 20 x 60 xi window). Same cycle count as the strip, same tolerance,
    and the held column stays at the background state."""
    m, u0, phi = _strip(13.65, 40.95, [2.6])
    held = make_model(m.grid, [ec_over_mu(0.29)], [0.28],
                      free=free_mask(m.grid, torch.float64, "cpu", hold_right=True))
    _, info_strip = relax(m, u0, phi, tol=1e-6)
    u, info = relax(held, u0, phi, tol=1e-6)
    assert info["residual"] < 1e-6 and info["cycles"] <= info_strip["cycles"] + 1, (info_strip, info)
    assert torch.equal(u[:, 1, :, -1], u0[:, 1, :, -1])
    assert strip_free(5, 4, u0, hold_right=True)[0, 1, :, -1].eq(0).all()


def _continued(fn, stop_at, *args, **kw):
    """``fn(*args, **kw)`` stopped at its ``stop_at``-th pause and continued from the carry it paused with, then at
    each later pause that many pauses on again (every pause of the run is a stop for stop_at = 1). Returns the
    result and the stages the carries came from."""
    stages, n = [], [0]

    def pause(carry):
        n[0] += 1
        if n[0] % stop_at:
            return False
        saved.append(carry)
        stages.append(carry["stage"])
        return True

    carry = None
    while True:
        saved = []
        out = fn(*args, pause=pause, carry=carry, **kw)
        if not out[-1].get("stopped"):
            return out, stages
        assert len(saved) == 1
        carry = saved[0]


def test_a_stopped_joint_relaxation_goes_on_to_bitwise_the_uninterrupted_one():
    """relax_joint stopped at any of its pauses (V-cycles of the first and last u relaxations, outer iterations)
    and continued from the carry it was stopped with ends where the uninterrupted relaxation does, bitwise (a
    noiseless seed crack: the mirror-symmetric projections included)."""
    m, u0, phi0 = _strip(13.65, 27.3, [0.9])
    u, phi, info = relax_joint(m, u0, phi0, tol=1e-9)
    assert info["converged"] and info["outer"] > 2 and info["cycles"] > 4
    for stop_at in (1, 4):
        (u1, phi1, info1), stages = _continued(relax_joint, stop_at, m, u0, phi0, tol=1e-9)
        assert torch.equal(u1, u) and torch.equal(phi1, phi) and info1 == info, stop_at
        if stop_at == 1:
            assert {"initial", "outer", "final"} <= set(stages), stages


def test_the_seed_cap_stops_only_the_first_u_relaxation_and_goes_on_bitwise():
    """relax(max_cycles=N) stops after N V-cycles, unconverged. relax_joint's seed_cycles caps its first u
    relaxation only: the last one still reaches tol; a cap above the uncapped count changes nothing, bitwise; a
    capped relaxation stopped at any pause goes on to bitwise the uninterrupted one."""
    m, u0, phi0 = _strip(13.65, 27.3, [0.9])
    _, solo = relax(m, u0, phi0, tol=1e-9)
    assert solo["cycles"] > 3
    _, capped_u = relax(m, u0, phi0, tol=1e-9, max_cycles=2)
    assert capped_u["cycles"] == 2 and capped_u["residual"] > 1e-9
    u, phi, info = relax_joint(m, u0, phi0, tol=1e-9)
    assert info["seed_cycles"] == solo["cycles"] and info["seed_residual"] == solo["residual"]
    u1, phi1, info1 = relax_joint(m, u0, phi0, tol=1e-9, seed_cycles=solo["cycles"] + 5)
    assert torch.equal(u1, u) and torch.equal(phi1, phi) and info1 == info
    u2, phi2, info2 = relax_joint(m, u0, phi0, tol=1e-9, seed_cycles=2)
    assert info2["seed_cycles"] == 2 and info2["seed_residual"] > 1e-9
    assert info2["converged"] and info2["residual"] < 1e-9 and not torch.equal(u2, u)
    (u3, phi3, info3), stages = _continued(relax_joint, 1, m, u0, phi0, tol=1e-9, seed_cycles=2)
    assert torch.equal(u3, u2) and torch.equal(phi3, phi2) and info3 == info2
    assert stages.count("initial") == 1, stages  # one pause in a 2-cycle first relaxation: after its first cycle


def test_a_stopped_multigrid_relaxation_goes_on_with_its_reference_and_counts():
    m, u0, phi = _strip(13.65, 27.3, [2.6])
    u, info = relax(m, u0, phi, tol=1e-8)
    rz0 = reference_residual(m, u0, phi)
    mirror = mirror_members(u0, phi)
    seen = []

    def pause(u_, its, cycles):
        seen.append((u_, its, cycles))
        return len(seen) == 2

    part, pinfo = relax(m, u0, phi, tol=1e-8, pause=pause)
    assert pinfo["stopped"] and pinfo["cycles"] == 2 < info["cycles"]
    u1, info1 = relax(m, part, phi, tol=1e-8, rz_ref=rz0, mirror=mirror, done=(pinfo["iterations"], pinfo["cycles"]))
    assert torch.equal(u1, u) and info1 == info


def test_member_sums_are_the_same_to_the_bit_on_any_thread_count():
    """The relaxation's dot products and energies (relax.member_sum): torch's one-step sum over a member's
    C x ny x nx elements splits them among the threads, so its rounding depended on the thread count (a 2 M
    node start differed in the last bits between one and two threads); summing each row whole, then the rows,
    does not. It is the float64 sum to float32 rounding."""
    from torchfrac.relax import member_sum

    x = torch.randn((1, 2, 478, 478), generator=torch.Generator().manual_seed(0))  # one member: split by threads
    threads = torch.get_num_threads()
    try:
        sums = []
        for n in (1, 2, 3):
            torch.set_num_threads(n)
            sums.append(member_sum(x))
    finally:
        torch.set_num_threads(threads)
    assert sums[0].shape == (1, 1, 1, 1)
    assert all(torch.equal(sums[0], s) for s in sums[1:])
    exact = x.double().sum(dim=(1, 2, 3), keepdim=True)
    assert torch.allclose(sums[0].double(), exact, rtol=0, atol=1e-5 * x.numel() ** 0.5)


@pytest.mark.slow
def test_the_relaxed_start_is_the_same_to_the_bit_on_one_and_two_threads():
    """fig3a_small's load on a 100 xi strip (478^2 nodes), whose start differed in the last bits (u to 1.5e-8)
    between one and two threads before the relaxation's sums were made thread-independent (~30 s each)."""
    import torchfrac
    from torchfrac.simulation import Simulation

    threads = torch.get_num_threads()
    states = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            cfg = torchfrac.compose(["experiment=fig3a_small", "load.G0_over_Gamma0=2.6", "geometry.H=100.17",
                                     "geometry.W=100.17", f"solver.threads={n}", "output.progress=false"])
            states.append(Simulation.from_config(cfg).state)
    finally:
        torch.set_num_threads(threads)
    for name in ("u", "p", "phi", "force", "rate", "strain"):
        assert torch.equal(getattr(states[0], name), getattr(states[1], name)), name
