"""The fused CPU kernel (torchfrac.kernels.cpu_kernel): same trajectories as step_fn, band and member threading, errors."""

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import kernels_required, strip
from test_relax import _cracked

from torchfrac.kernels import abi, build, cpu_kernel, fast
from torchfrac.kernels.abi import FUSED_MATERIALS
from torchfrac.kernels.fast import make_advance
from torchfrac.model import _triangle_F, cell_weights, nodal_mass, strain_energy, void_mask
from torchfrac.relax import coarse_level, fine_level, strip_free
from torchfrac.state import STATE_FIELDS
from torchfrac.stepper import init_fn, step_fn

# Skipped where the kernel cannot be built, unless kernels are required (CI): then every test here runs and a
# kernel that does not compile fails them with the compiler's message (test_kernel_builds shows it first).
pytestmark = pytest.mark.skipif(not kernels_required() and not build.available(),
                                reason="the fused CPU kernel cannot be built here")
DT = 0.005


def test_kernel_builds():
    """The kernel builds and loads (RuntimeError with the compiler's output otherwise) and reports its ABI; the
    build's names are cpu_kernel's too."""
    lib = build.library()
    assert lib.torchfrac_fused_abi() == abi.ABI and build.available()
    for name in ("ABI", "FLAGS", "SOURCE", "available", "cache_dir", "compiler", "library"):
        assert getattr(cpu_kernel, name) is getattr(abi if name == "ABI" else build, name), name


def _rel(a, b):
    return max(float((getattr(a, k) - getattr(b, k)).abs().max() / getattr(b, k).abs().max().clamp_min(1e-300))
               for k in STATE_FIELDS)


def _eager(m, s, n):
    for _ in range(n):
        s = step_fn(m, s, DT)
    return s


@pytest.fixture
def threads(monkeypatch):
    """Set torch's thread count (the kernel's) for one test, and restore it; the fused step's grain
    (FUSED_NODES_PER_THREAD) is 1 meanwhile, so that these small grids really run on the threads asked for."""
    monkeypatch.setattr(cpu_kernel, "FUSED_NODES_PER_THREAD", 1)
    old = torch.get_num_threads()
    yield torch.set_num_threads
    torch.set_num_threads(old)


@pytest.mark.parametrize("elasticity, mass", [("neo_hookean", "degraded"), ("neo_hookean", "constant"),
                                              ("linear", "degraded")])
def test_fused_trajectory_matches_eager_float64(elasticity, mass, threads):
    """300 steps of a growing crack (several members, row bands on two threads) agree with step_fn to round-off."""
    threads(2)
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9], elasticity=elasticity, mass=mass, relax_u=False)
    ref = _eager(m, s, 300)
    out = cpu_kernel.FusedAdvance(m, DT)(s, 300)
    assert (out.phi < 0.5).sum() > (s.phi < 0.5).sum() and (ref.phi - s.phi).abs().max() > 1e-3  # the crack moved
    assert _rel(out, ref) < 1e-11
    torch.testing.assert_close(out.dissipated, ref.dissipated, rtol=1e-11, atol=0)


def test_fused_without_void_quench_matches_eager():
    """A broken block with moving void nodes, the quench off: as step_fn (with the quench: tests/test_backends.py)."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False)
    m = dataclasses.replace(m, void_quench=False)
    phi = s.phi.clone()
    phi[..., 8:13, 5:15] = 0.0
    p = 1e-4 * torch.randn(s.p.shape, generator=torch.Generator().manual_seed(3), dtype=s.p.dtype) * m.free
    s = init_fn(m, s.u, p, phi)
    assert void_mask(m, nodal_mass(m, cell_weights(m, s.phi)[1])).any()
    ref = _eager(m, s, 20)
    out = cpu_kernel.FusedAdvance(m, DT)(s, 20)
    assert _rel(out, ref) < 1e-11
    torch.testing.assert_close(out.dissipated, ref.dissipated, rtol=1e-11, atol=0)


@pytest.mark.parametrize("members", [1, 2, 3])
def test_threads_split_rows_or_members_without_changing_the_fields(members, threads):
    """One thread, two threads in row bands (B = 1, 3) or whole members (B = 2): the same fields bit for bit."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9][:members], relax_u=False)
    adv = cpu_kernel.FusedAdvance(m, DT)
    threads(1)
    one = adv(s, 40)
    threads(2)
    two = adv(s, 40)
    for k in ("u", "p", "phi", "force", "rate", "strain"):
        assert torch.equal(getattr(one, k), getattr(two, k)), k
    torch.testing.assert_close(two.dissipated, one.dissipated, rtol=1e-13, atol=0)  # partial sums in bands


def test_band_sums_stay_per_member_with_odd_step_counts(threads):
    """Row bands, three members, calls of odd n (the partial-sum buffers alternate across member boundaries)."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9], relax_u=False)
    adv = cpu_kernel.FusedAdvance(m, DT)
    threads(2)
    x, ref = s, s
    for n in (1, 3, 1, 5, 1, 1, 7):
        x, ref = adv(x, n), _eager(m, ref, n)
    assert _rel(x, ref) < 1e-12
    torch.testing.assert_close(x.dissipated, ref.dissipated, rtol=1e-12, atol=0)


def test_a_smaller_thread_team_than_asked_for_still_covers_the_grid(tmp_path):
    """OMP_THREAD_LIMIT=1 gives the kernel one thread when it asks for two: the work is split by the real team."""
    code = f"""
import sys, torch
sys.path.insert(0, {str(Path(__file__).parent)!r})
from helpers import kernels_required, strip
from test_relax import _cracked
from torchfrac.kernels import cpu_kernel
from torchfrac.stepper import step_fn
torch.set_num_threads(2)
cpu_kernel.FUSED_NODES_PER_THREAD = 1
m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9], relax_u=False)
out, ref = cpu_kernel.FusedAdvance(m, 0.005)(s, 20), s
for _ in range(20):
    ref = step_fn(m, ref, 0.005)
print(max(float((getattr(out, k) - getattr(ref, k)).abs().max()) for k in ("u", "p", "phi", "rate")))
"""
    env = {**os.environ, "OMP_THREAD_LIMIT": "1"}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert float(res.stdout.strip().splitlines()[-1]) < 1e-12


@pytest.mark.parametrize("ny_nx", [(2, 2), (3, 7), (9, 5), (17, 33)])
def test_small_and_odd_grids(ny_nx, threads):
    """Grids down to 2 x 2 nodes, and row bands of a few rows (halo wider than the band), match step_fn."""
    from torchfrac.grid import Grid
    from torchfrac.model import make_model

    ny, nx = ny_nx
    g = Grid(nx=nx, ny=ny, dx=0.21)
    m = make_model(g, [0.17], [0.28])
    gen = torch.Generator().manual_seed(1)
    u = 0.02 * torch.randn(1, 2, ny, nx, generator=gen, dtype=torch.float64)
    p = 1e-3 * torch.randn(1, 2, ny, nx, generator=gen, dtype=torch.float64)
    phi = 0.6 + 0.4 * torch.rand(1, 1, ny, nx, generator=gen, dtype=torch.float64)
    s = init_fn(m, u, p, phi)
    threads(2)
    assert _rel(cpu_kernel.FusedAdvance(m, DT)(s, 5), _eager(m, s, 5)) < 1e-12


def test_steps_chain_and_the_input_is_untouched():
    """n steps in one call = n calls of one step (output buffers alternate); n = 0 returns the state."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    before = {k: getattr(s, k).clone() for k in STATE_FIELDS}
    adv = cpu_kernel.FusedAdvance(m, DT)
    x = s
    for _ in range(7):
        x = adv(x, 1)
    for n_call in (adv(s, 7), adv(adv(s, 4), 3)):
        for k in STATE_FIELDS:
            assert torch.equal(getattr(n_call, k), getattr(x, k)), k
    assert adv(s, 0) is s
    assert all(torch.equal(getattr(s, k), before[k]) for k in STATE_FIELDS)
    kept = adv(s, 2)  # results of earlier calls never share memory with the scratch set of later ones
    copy = {k: getattr(kept, k).clone() for k in STATE_FIELDS}
    for n in (1, 2, 3, 2):
        adv(kept, n)
    assert all(torch.equal(getattr(kept, k), copy[k]) for k in STATE_FIELDS)


def test_streamed_stores_write_the_same_state(monkeypatch, threads):
    """Non-temporal stores of the next State (the path of States larger than the cache, forced here on a small
    grid): the same fields bit for bit as plain stores, on one thread and in row bands, float32 and float64."""
    for dtype in (torch.float64, torch.float32):
        m, s, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False, dtype=dtype)
        adv = cpu_kernel.FusedAdvance(m, DT)
        for n_threads in (1, 2):
            threads(n_threads)
            monkeypatch.setattr(cpu_kernel, "STREAM_MIN_BYTES", 2**62)
            plain = adv(s, 7)
            monkeypatch.setattr(cpu_kernel, "STREAM_MIN_BYTES", 0)
            streamed = adv(s, 7)
            for k in STATE_FIELDS:
                assert torch.equal(getattr(plain, k), getattr(streamed, k)), (dtype, n_threads, k)


@pytest.mark.parametrize("cols", [1, 5, 13])
def test_column_tiles_match_one_tile_and_eager(cols, monkeypatch, threads):
    """Column tiles (cpu_kernel.TILE_COLUMNS; 4 halo columns recomputed on either side, the tile edge treated as a
    free edge in the halo): the same fields as one tile to round-off (a column's place in the vector loops moves
    with the tiling: main loop or epilogue), bit for bit across thread counts and plain or streamed stores; whole
    members (B = 3 on 1 and 3 threads) and row bands (2 threads); all match step_fn."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9], relax_u=False)
    ref = _eager(m, s, 25)
    one = cpu_kernel.FusedAdvance(m, DT)(s, 25)
    assert m.grid.nx > 3 * cols
    monkeypatch.setattr(cpu_kernel, "TILE_COLUMNS", cols)
    first = None
    for n_threads, stream in ((1, False), (2, True), (3, False)):
        threads(n_threads)
        monkeypatch.setattr(cpu_kernel, "STREAM_MIN_BYTES", 0 if stream else 2**62)
        out = cpu_kernel.FusedAdvance(m, DT)(s, 25)
        assert _rel(out, one) < 1e-13 and _rel(out, ref) < 1e-11
        first = first or out
        for k in ("u", "p", "phi", "force", "rate", "strain"):
            assert torch.equal(getattr(out, k), getattr(first, k)), (n_threads, k)
        torch.testing.assert_close(out.dissipated, first.dissipated, rtol=1e-13, atol=0)


def test_irregular_constant_rows_match_eager():
    """Held nodes scattered over interior rows and a locally changed area: the kernel reads its per-node constants
    as distinct rows (cpu_kernel.FusedAdvance), and every row still gets its own."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False)
    free = m.free.clone()
    free[0, 0, 5, 7] = 0.0
    free[0, 1, 9, 3] = 0.0
    free[0, :, 12, 20:23] = 0.0
    area = m.area.clone()
    area[0, 0, 7, 11] *= 1.25
    m = dataclasses.replace(m, free=free, area=area)
    adv = cpu_kernel.FusedAdvance(m, DT)
    assert adv.n_rows >= 6
    s = s.replace(p=s.p * free, u=s.u)
    assert _rel(adv(s, 30), _eager(m, s, 30)) < 1e-11


def test_fused_float32_follows_eager_float32():
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False, dtype=torch.float32)
    assert _rel(cpu_kernel.FusedAdvance(m, DT)(s, 50), _eager(m, s, 50)) < 1e-4


def test_wrong_state_and_unsupported_models_are_refused():
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    adv = cpu_kernel.FusedAdvance(m, DT)
    with pytest.raises(ValueError, match=r"State\.u: .* the model needs"):
        adv(s.replace(u=s.u.float()), 1)
    with pytest.raises(ValueError, match=r"State\.phi"):
        adv(s.replace(phi=s.phi[..., :-1]), 1)
    with pytest.raises(ValueError, match="n_steps"):
        adv(s, -1)
    per_member = dataclasses.replace(m, free=m.free.expand(2, -1, -1, -1))
    assert "per-member" in cpu_kernel.unsupported(per_member)
    with pytest.raises(ValueError, match="does not support"):
        cpu_kernel.FusedAdvance(per_member, DT)


def test_make_advance_picks_the_fused_kernel_and_inductor_on_request():
    m, _, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    for mode in ("auto", "true"):
        assert make_advance(m, DT, mode).path == "fused"
    assert make_advance(m, DT, "false").path == "eager"
    assert make_advance(m, DT, "auto", cpu_kernel="inductor").path == "eager"  # tiny run: not worth a compile
    with pytest.raises(ValueError, match=r"solver\.cpu_kernel=.*allowed: fused, inductor"):
        make_advance(m, DT, "auto", cpu_kernel="triton")


def test_a_failed_build_reports_the_compiler_error(tmp_path, monkeypatch):
    """No usable compiler output: a RuntimeError with the compiler's message; nothing half-written is cached."""
    cxx = tmp_path / "broken-cxx"
    cxx.write_text("#!/bin/sh\necho 'broken-cxx: cannot compile today' >&2\nexit 1\n")
    cxx.chmod(0o755)
    monkeypatch.setenv("TORCHFRAC_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(RuntimeError, match="cannot compile today"):
        build._build(str(cxx))
    assert list((tmp_path / "cache").iterdir()) == []


def test_unavailable_kernel_falls_back_to_torch_compile_or_eager(monkeypatch):
    m, _, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    monkeypatch.setattr(build, "available", lambda: False)
    assert make_advance(m, DT, "auto").path == "eager"
    if fast.compile_available("cpu"):
        assert make_advance(m, DT, "true").path == "inductor"


def _elastic_case(law: str, dtype=torch.float64):
    """A stretched, cracked and randomly disturbed strip (det F down to about 0: the J_min branch and the guard)."""
    m, u, phi, _ = _cracked(8.4, 16.8, [2.0, 2.6], 0.29)
    m = dataclasses.replace(m, elasticity=law)
    gen = torch.Generator().manual_seed(3)
    u = (u + 0.12 * torch.randn(u.shape, generator=gen, dtype=u.dtype)).to(dtype)
    return m, u, phi


@pytest.mark.parametrize("law", FUSED_MATERIALS)
def test_elastic_kernel_is_the_relaxation_force_and_cell_energy(law):
    """The C++ force and <W>_c equal the torch formulas (Level with kernel=False) to round-off, on the model's grid, on
    a coarse grid with rectangular cells, with a per-member free mask, in float32 too; the force is minus the
    gradient of the discrete elastic energy (autograd)."""
    m, u, phi = _elastic_case(law)
    fine = fine_level(m, phi)
    coarse = coarse_level(m, phi, 41, 22, lambda nx, ny: strip_free(nx, ny, u))
    uc = torch.nn.functional.interpolate(u, size=(22, 41), mode="bilinear", align_corners=True)
    det = None
    for lev, x in ((fine, u), (coarse, uc), (dataclasses.replace(fine, free=fine.free.expand(2, -1, -1, -1) * 1.0), u)):
        ref = dataclasses.replace(lev, kernel=False)
        assert lev._kernel_law(x) == law and ref._kernel_law(x) is None
        f, f_ref = lev.force(x), ref.force(x)
        assert float((f - f_ref).abs().max()) < 1e-13 * float(f_ref.abs().max())
        e, e_ref = lev.energy(x), ref.energy(x)
        assert float(((e - e_ref) / e_ref).abs().max()) < 1e-13
        if det is None:
            E = torch.nn.functional.conv2d(x, m.st.edge2, groups=2)
            F11, F12, F21, F22 = _triangle_F(E)
            det = F11 * F22 - F12 * F21
    if law == "neo_hookean":
        assert float(det.min()) < m.j_guard  # the guard's branch is exercised
    xg = u.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(dataclasses.replace(fine, kernel=False).energy(xg).sum(), xg)
    assert torch.allclose(fine.force(u), -g * fine.free, rtol=0, atol=1e-12 * float(g.abs().max()))
    _, u32, _ = _elastic_case(law, torch.float32)
    lev32 = dataclasses.replace(fine, w=fine.w.float(), free=fine.free.float())
    f32 = lev32.force(u32)
    assert f32.dtype == torch.float32
    assert float((f32.double() - fine.force(u32.double())).abs().max()) < 1e-4 * float(f32.abs().max())


def test_elastic_kernel_does_not_depend_on_the_thread_count(monkeypatch):
    """Each node sums its four cells in one order, whatever the row bands: 1, 2 and 3 threads agree bitwise
    (the grain that keeps small grids on one thread lowered so that this grid is split)."""
    monkeypatch.setattr(cpu_kernel, "NODES_PER_THREAD", 64)
    m, u, phi = _elastic_case("neo_hookean")
    fine = fine_level(m, phi)
    n0 = torch.get_num_threads()
    try:
        out = []
        for n in (1, 2, 3):
            torch.set_num_threads(n)
            out.append((fine.force(u), fine.energy(u)))
    finally:
        torch.set_num_threads(n0)
    for f, e in out[1:]:
        assert torch.equal(f, out[0][0]) and torch.equal(e, out[0][1])


def test_cell_energy_comes_from_the_kernel_and_matches_torch(monkeypatch):
    """kernels.cell_energy (the diagnostics', the snapshots' and the phase flow's <W>_c) is the kernel's; it
    equals model.strain_energy's torch formulas, with the stress and without, to round-off."""
    from torchfrac.kernels import cell_energy

    calls = []
    elastic = cpu_kernel.elastic
    monkeypatch.setattr(cpu_kernel, "elastic", lambda *a, **k: calls.append(1) or elastic(*a, **k))
    m, u, _ = _elastic_case("neo_hookean")
    Wk = cell_energy(m, u)
    assert calls == [1]  # the kernel's one pass
    Wn, none = strain_energy(m, u, need_stress=False)
    Wt, sig = strain_energy(m, u)
    assert none is None and sig is not None and torch.equal(Wn, Wt)
    assert float((Wk - Wt).abs().max()) < 1e-13 * float(Wt.abs().max())


def test_phase_flow_kernel_takes_the_same_steps_as_the_torch_loop():
    """relax.phi_flow on the C++ kernel equals its torch loop to round-off: a stretched seed crack whose phi breaks
    ahead of the tip and heals up to the cap, one member held (inactive), the box's inner edge held."""
    from torchfrac.relax import crack_box, phi_flow
    from torchfrac.stability import phi_dt_limit

    m, u, phi, _ = _cracked(16.8, 16.8, [2.0, 2.6], 0.29)
    gen = torch.Generator().manual_seed(5)
    noisy = phi * (1.0 - 0.05 * torch.rand(phi.shape, generator=gen, dtype=phi.dtype))
    phi = torch.where(phi < 0.99, noisy, phi)  # the seed's phi disturbed, the box stays around it
    box = crack_box(phi, m.grid.dx)
    h = 0.5 * phi_dt_limit(m.grid.dx)
    active = torch.tensor([True, False])
    cap = torch.ones_like(phi)
    pk, ck = phi_flow(m, u, phi, cap, box, h, 40, keep=0.5, active=active)
    pt, ct = phi_flow(m, u, phi, cap, box, h, 40, keep=0.5, active=active, kernel=False)
    assert float(ct[0]) > 1e-3 and float(ct[1]) == 0.0  # it moved, the held member did not
    assert float((pk - pt).abs().max()) < 1e-13 and torch.equal(pk[1], phi[1])
    assert float((ck - ct).abs().max()) < 1e-13
    j0, _, i0, i1 = box
    assert j0 > 0 and torch.equal(pk[0, :, j0, i0:i1], phi[0, :, j0, i0:i1])  # the box's inner edge holds


def test_a_small_batch_steps_on_fewer_threads_than_torch_has():
    """The fused step's grain: the default strip (18.7k nodes) on one thread, 512^2 on two, whatever
    torch's count (a barrier per step on a busy machine costs a time slice; FUSED_NODES_PER_THREAD)."""
    old = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        assert cpu_kernel.fused_threads(18718) == 1 and cpu_kernel.fused_threads(2 * 18718) == 1
        assert cpu_kernel.fused_threads(512 * 512) == 2 and cpu_kernel.fused_threads(1430 * 1430) == 2
        torch.set_num_threads(1)
        assert cpu_kernel.fused_threads(1430 * 1430) == 1
    finally:
        torch.set_num_threads(old)
