"""The fast paths (torchfrac.fast): same trajectories as step_fn, the solver.compile switch, bench smoke test."""

import importlib.util
from pathlib import Path

import pytest
import torch
from helpers import strip

import torchfrac
from torchfrac.fast import compile_available, make_advance, resolve_mode, staged_step
from torchfrac.simulation import Simulation
from torchfrac.stepper import step_fn

FIELDS = ("u", "p", "phi", "force", "rate", "strain", "dissipated")
TINY = ["geometry.H=4.41", "geometry.W=8.4", "geometry.end_margin=1", "time.t_end=1", "output.progress=false",
        "init=released"]
needs_compile = pytest.mark.skipif(not compile_available("cpu"), reason="no C++ compiler for torch.compile")


def _rel(a, b):
    return max(float((getattr(a, k) - getattr(b, k)).abs().max() / getattr(b, k).abs().max().clamp_min(1e-300))
               for k in FIELDS)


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
    adv = make_advance(m, 0.005, "true")
    assert adv.compiled
    ref = _eager(m, s, 0.005, 300)
    out = adv(s, 300)
    assert (out.phi < 0.5).sum() > 0 and (ref.phi - s.phi).abs().max() > 1e-3  # something happened
    assert _rel(out, ref) < 1e-10


@pytest.mark.slow
@needs_compile
def test_compiled_trajectory_matches_eager_float32():
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], dtype=torch.float32)
    ref = _eager(m, s, 0.005, 300)
    out = make_advance(m, 0.005, "true")(s, 300)
    assert _rel(out, ref) < 1e-3


def test_switch_false_is_eager_and_auto_small_cpu_is_eager():
    sim = Simulation.from_config(torchfrac.compose([*TINY, "solver.compile=false"]))
    assert sim.cfg.solver.compile == "false"
    sim.advance(2)
    assert sim._advance[1].compiled is False
    assert resolve_mode("auto", sim.model) is False  # tiny CPU batch: eager
    assert make_advance(sim.model, sim.dt, "false").compiled is False


@pytest.mark.parametrize("value", ["maybe", "yes", "1"])
def test_switch_invalid_names_key_and_allowed(value):
    with pytest.raises(ValueError, match=r"solver\.compile=.*allowed: auto, true, false"):
        Simulation.from_config(torchfrac.compose([*TINY, f"solver.compile={value}"]))


def test_make_advance_rejects_unknown_mode():
    m, _, _ = strip(H=4.2, W=8.4, relax_u=False)
    with pytest.raises(ValueError, match="solver.compile"):
        make_advance(m, 0.005, "fast")


def test_bench_quick_correctness_check():
    path = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"
    spec = importlib.util.spec_from_file_location("bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rc = bench.main(["--quick", "--sizes", "33", "--batches", "1,2", "--paths", "eager,staged-eager", "--no-write",
                     "--min-time", "0.01", "--threads", str(torch.get_num_threads())])
    assert rc == 0


def test_auto_compiles_long_cpu_runs_only_where_a_compiler_exists():
    m, _, _ = strip(H=4.2, W=8.4, relax_u=False)
    cells = m.grid.n_cells
    assert resolve_mode("auto", m, n_steps=100) is False
    assert resolve_mode("auto", m, n_steps=int(2e8 / cells)) is compile_available("cpu")


def test_auto_falls_back_to_eager_when_the_compile_fails(monkeypatch, caplog):
    from torchfrac import fast

    m, s, _ = strip(H=4.2, W=8.4, relax_u=False)

    def broken(model, dt, **kw):
        def step(state):
            raise RuntimeError("no compiler today")
        return step

    monkeypatch.setattr(fast, "compiled_step", broken)
    monkeypatch.setattr(fast, "resolve_mode", lambda mode, model, n_steps=None: True)
    adv = fast.make_advance(m, 0.005, "auto")
    out = adv(s, 3)
    ref = make_advance(m, 0.005, "false")(s, 3)
    assert adv.compiled is False and "running eager" in caplog.text
    assert torch.equal(out.u, ref.u) and torch.equal(out.phi, ref.phi)
    with pytest.raises(RuntimeError, match="no compiler today"):
        fast.make_advance(m, 0.005, "true")(s, 1)
