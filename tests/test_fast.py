"""The fast paths (torchfrac.kernels.fast): same trajectories as step_fn, the solver.compile switch, bench smoke test."""

import itertools
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import import_triton, kernels_required, load_script, strip

import torchfrac
from torchfrac.kernels import cpu_kernel, fast, staged
from torchfrac.kernels.fast import compile_available, make_advance, resolve_mode, staged_step
from torchfrac.simulation import Simulation
from torchfrac.state import STATE_FIELDS
from torchfrac.stepper import step_fn

TINY = ["geometry.H=4.41", "geometry.W=8.4", "geometry.end_margin=1", "time.t_end=1", "output.progress=false",
        "init=released"]
needs_compile = pytest.mark.skipif(not kernels_required() and not compile_available("cpu"),
                                   reason="no C++ compiler for torch.compile")


def _rel(a, b):
    return max(float((getattr(a, k) - getattr(b, k)).abs().max() / getattr(b, k).abs().max().clamp_min(1e-300))
               for k in STATE_FIELDS)


def _eager(m, s, dt, n):
    for _ in range(n):
        s = step_fn(m, s, dt)
    return s


@pytest.mark.parametrize("elasticity, mass", [("neo_hookean", "degraded"), ("neo_hookean", "constant"),
                                              ("linear", "degraded")])
def test_staged_step_is_step_fn(elasticity, mass):
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], elasticity=elasticity, mass=mass, relax_u=False)
    s = s.replace(p=1e-3 * torch.randn_like(s.p) * m.free)
    a, b = s, s
    for _ in range(5):
        a, b = step_fn(m, a, 0.005), staged_step(m, b, 0.005)
    assert _rel(b, a) < 1e-12


@needs_compile
def test_compiled_trajectory_matches_eager_float64():
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False)
    adv = make_advance(m, 0.005, "true", cpu_kernel="inductor")
    assert adv.path == "inductor"
    ref = _eager(m, s, 0.005, 300)
    out = adv(s, 300)
    assert (out.phi < 0.5).sum() > 0 and (ref.phi - s.phi).abs().max() > 1e-3  # something happened
    assert _rel(out, ref) < 1e-10


@pytest.mark.parametrize("members, nodes, sizes", [
    (16, 512 * 512, [4, 4, 4, 4]), (16, 128 * 128, [16]), (5, 2**20, [1] * 5), (3, 2**21, [1, 1, 1]),
    (7, 300_000, [3, 2, 2]), (1, 4096 * 4096, [1])])
def test_cpu_groups_cover_the_batch_in_near_equal_groups(members, nodes, sizes):
    groups = fast.cpu_groups(members, nodes)
    assert [g.stop - g.start for g in groups] == sizes
    assert groups[0].start == 0 and groups[-1].stop == members
    assert all(a.stop == b.start for a, b in itertools.pairwise(groups))


@needs_compile
def test_grouped_cpu_batch_is_the_whole_batch(monkeypatch):
    """A batch run in member groups (large CPU batches) gives every member the trajectory of the whole batch."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2, 2.9], relax_u=False)
    whole = make_advance(m, 0.005, "true", cpu_kernel="inductor")
    monkeypatch.setattr(staged, "CPU_GROUP_NODES", m.grid.ny * m.grid.nx)  # one member per group
    grouped = make_advance(m, 0.005, "true", cpu_kernel="inductor")
    assert isinstance(grouped, fast._Grouped) and len(grouped.groups) == 3
    a, b = whole(s, 60), grouped(s, 60)
    assert (a.phi < 0.5).sum() > 0
    assert _rel(b, a) < 1e-12
    assert torch.allclose(b.dissipated, a.dissipated, rtol=1e-12, atol=0)


@pytest.mark.slow
@needs_compile
def test_compiled_trajectory_matches_eager_float32():
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], dtype=torch.float32)
    ref = _eager(m, s, 0.005, 300)
    out = make_advance(m, 0.005, "true", cpu_kernel="inductor")(s, 300)
    assert _rel(out, ref) < 1e-3


def test_switch_false_is_eager_and_auto_small_cpu_is_fused_or_eager():
    sim = Simulation.from_config(torchfrac.compose([*TINY, "solver.compile=false"]))
    assert sim.cfg.solver.compile == "false"
    sim.advance(2)
    assert sim._advance[1].compiled is False and sim._advance[1].path == "eager"
    assert resolve_mode("auto", sim.model, cpu_kernel="inductor") is False  # tiny CPU batch: not worth a compile
    assert resolve_mode("auto", sim.model) is cpu_kernel.available()  # the fused kernel costs no compile per run
    assert make_advance(sim.model, sim.dt, "false").compiled is False
    sim = Simulation.from_config(torchfrac.compose([*TINY, "solver.cpu_kernel=inductor"]))
    sim.advance(2)
    assert sim._advance[1].path == "eager"


def test_cpu_kernel_switch_invalid_names_key_and_allowed():
    with pytest.raises(ValueError, match=r"solver\.cpu_kernel=.*fused.*inductor"):
        Simulation.from_config(torchfrac.compose([*TINY, "solver.cpu_kernel=cuda"]))


def test_cuda_kernel_switch_invalid_names_key_and_allowed():
    with pytest.raises(ValueError, match=r"solver\.cuda_kernel=.*staged.*fused"):
        Simulation.from_config(torchfrac.compose([*TINY, "solver.cuda_kernel=cuda"]))
    m = Simulation.from_config(torchfrac.compose(TINY)).model
    with pytest.raises(ValueError, match=r"solver\.cuda_kernel='x'"):
        make_advance(m, 0.005, "false", cuda_kernel="x")


def test_cuda_kernel_leaves_the_cpu_path_alone():
    sim = Simulation.from_config(torchfrac.compose([*TINY, "solver.cuda_kernel=fused"]))
    sim.advance(2)
    assert sim._advance[1].path == ("fused" if cpu_kernel.available() else "eager")


def test_fused_cuda_kernel_falls_back_to_the_staged_step_where_unsupported(caplog):
    """A model the fused Triton kernel cannot run (here: a CPU model) gets the staged step, with a warning."""
    import_triton()
    m = Simulation.from_config(torchfrac.compose(TINY)).model
    with caplog.at_level(logging.WARNING, logger="torchfrac"):
        _, path = fast._cuda_step(m, 0.005, "fused")
    assert path == "triton" and "cuda_kernel=fused is unavailable (device cpu" in caplog.text
    assert fast._cuda_step(m, 0.005, "staged")[1] == "triton"


def test_run_clock_starts_after_the_step_path_is_built(monkeypatch):
    """Building the step (the fused kernel's one-time build) is not counted in the run's stepping wall time."""
    import time

    from torchfrac import simulation

    build_cost = 1.0e4  # seconds the build takes on a clock the test controls (no sleeping, no real timing)
    offset = [0.0]
    real = time.perf_counter
    monkeypatch.setattr(simulation._time, "perf_counter", lambda: real() + offset[0])

    def slow_build(*args, **kw):
        offset[0] += build_cost
        return make_advance(*args, **kw)

    monkeypatch.setattr(simulation, "make_advance", slow_build)
    sim = Simulation.from_config(torchfrac.compose(TINY))
    assert offset[0] == 0, "the step path is built by run(), not before"
    sim.run()
    assert offset[0] == build_cost
    assert 0 < sim.wall_time < build_cost


@pytest.mark.parametrize("value", ["maybe", "yes", "1"])
def test_switch_invalid_names_key_and_allowed(value):
    with pytest.raises(ValueError, match=r"solver\.compile=.*allowed: auto, true, false"):
        Simulation.from_config(torchfrac.compose([*TINY, f"solver.compile={value}"]))


def test_make_advance_rejects_unknown_mode():
    m, _, _ = strip(H=4.2, W=8.4, relax_u=False)
    with pytest.raises(ValueError, match="solver.compile"):
        make_advance(m, 0.005, "fast")


def test_bench_quick_correctness_check():
    bench = load_script("bench")
    rc = bench.main(["--quick", "--sizes", "33", "--batches", "1,2", "--paths", "eager,staged-eager,compiled", "--no-write",
                     "--min-time", "0.01", "--threads", str(torch.get_num_threads())])
    assert rc == 0


def test_auto_compiles_long_cpu_runs_only_where_a_compiler_exists():
    m, _, _ = strip(H=4.2, W=8.4, relax_u=False)
    cells = m.grid.n_cells
    assert resolve_mode("auto", m, n_steps=100, cpu_kernel="inductor") is False
    assert resolve_mode("auto", m, n_steps=int(2e8 / cells), cpu_kernel="inductor") is compile_available("cpu")


def test_auto_falls_back_to_eager_when_the_compile_fails(monkeypatch, caplog):

    m, s, _ = strip(H=4.2, W=8.4, relax_u=False)

    def broken(model, dt, **kw):
        def step(state):
            raise RuntimeError("no compiler today")
        return step

    monkeypatch.setattr(staged, "compiled_step", broken)
    monkeypatch.setattr(fast, "resolve_mode", lambda mode, model, n_steps=None, cpu_kernel="fused": True)
    adv = fast.make_advance(m, 0.005, "auto", cpu_kernel="inductor")
    out = adv(s, 3)
    ref = _eager(m, s, 0.005, 3)
    assert adv.compiled is False and "running eager" in caplog.text
    assert torch.equal(out.u, ref.u) and torch.equal(out.phi, ref.phi)
    with pytest.raises(RuntimeError, match="no compiler today"):
        fast.make_advance(m, 0.005, "true", cpu_kernel="inductor")(s, 1)


def test_import_asks_torch_for_huge_pages_before_any_tensor_exists():
    """``import torchfrac`` first sets THP_MEM_ALLOC_ENABLE=1 (docs/performance.md), and keeps a user's choice."""
    code = "import torchfrac, os; print(os.environ['THP_MEM_ALLOC_ENABLE'])"
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"
    out = subprocess.run([sys.executable, "-c", code], env={**env, "THP_MEM_ALLOC_ENABLE": "0"},
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_solver_core_and_bench_import_with_torch_alone():
    """torchfrac.kernels.fast and scripts/benchmarks/bench.py (what gpu_check.sh runs) import no Hydra, OmegaConf, xarray, netCDF4:
    a GPU machine's image may hold torch and Triton only."""
    bench = Path(__file__).resolve().parent.parent / "scripts" / "benchmarks" / "bench.py"
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.spec_from_file_location('bench', {str(bench)!r})\n"
            "spec.loader.exec_module(importlib.util.module_from_spec(spec))\n"
            "import torchfrac.kernels.fast, torchfrac.stepper\n"
            "try:\n    import torchfrac.kernels.triton_kernel\nexcept ImportError:\n    pass\n"
            "print(sorted(m for m in ('hydra', 'omegaconf', 'xarray', 'netCDF4') if m in sys.modules))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "[]"
