"""The in-process memo of the start's relaxation: a second identical start reuses it bitwise, any change of an
input (load, seed phi, threads) recomputes, and the caller's copy is its own."""
import torch

import torchfrac
from torchfrac import start_cache, start_file
from torchfrac.simulation import Simulation

STRIP = ["geometry.H=8.19", "geometry.W=12.6", "geometry.end_margin=1", "output.progress=false"]


def _calls(monkeypatch):
    seen = []
    real = start_file.relaxation

    def spy(fn, *a, **kw):
        out, how = real(fn, *a, **kw)
        seen.append(how == "memo")
        return out, how

    monkeypatch.setattr("torchfrac.start_file.relaxation", spy)
    return seen


def test_an_identical_start_reuses_the_relaxation_bitwise(monkeypatch):
    start_cache.clear()
    seen = _calls(monkeypatch)
    relaxed = [*STRIP, "init=relaxed"]
    a = Simulation.from_config(torchfrac.compose(relaxed))
    b = Simulation.from_config(torchfrac.compose([*relaxed, "time.t_end=7", "time.dt=0.004"]))  # the same start
    assert seen == [False, True]
    for f in ("u", "p", "phi"):
        assert torch.equal(getattr(a.state, f), getattr(b.state, f)), f
    assert a.relax_info == b.relax_info


def test_the_preload_start_goes_through_the_memo(monkeypatch):
    """init=preload (the default): the joint relaxation (here a stand-in that counts its calls) runs once for two
    identical starts."""
    start_cache.clear()
    calls = []

    def fake_relax_joint(model, u, phi, **kw):
        calls.append(kw["phi_tol"])
        return u, phi, {"outer": 1, "phi_change": 0.0, "converged": True, "cycles": 0, "residual": 0.0,
                        "iterations": 0}

    monkeypatch.setattr("torchfrac.build.relax_joint", fake_relax_joint)
    a = Simulation.from_config(torchfrac.compose(STRIP))
    b = Simulation.from_config(torchfrac.compose([*STRIP, "time.t_end=7"]))
    assert len(calls) == 1 and torch.equal(a.state.u, b.state.u)
    Simulation.from_config(torchfrac.compose([*STRIP, "init.phi_tol=1e-6"]))
    assert calls == [1e-5, 1e-6]


def test_a_different_input_is_not_reused(monkeypatch):
    """init=relaxed (u only, cheaper); loads above init.preload share the preload's relaxation, so 1.5 vs 2.0
    here differ only because this start relaxes at the load itself."""
    start_cache.clear()
    seen = _calls(monkeypatch)
    relaxed = [*STRIP, "init=relaxed"]
    a = Simulation.from_config(torchfrac.compose(relaxed))
    monkeypatch.setenv("TORCHFRAC_START_CACHE", "0")
    b = Simulation.from_config(torchfrac.compose(relaxed))
    assert torch.equal(a.state.u, b.state.u)  # recomputed without the memo: the same equilibrium, bitwise
    monkeypatch.delenv("TORCHFRAC_START_CACHE")
    Simulation.from_config(torchfrac.compose([*relaxed, "load.G0_over_Gamma0=1.5"]))
    Simulation.from_config(torchfrac.compose([*relaxed, "noise=quenched"]))
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(threads + 1)  # another order of the reductions: not the same computation
        Simulation.from_config(torchfrac.compose(relaxed))
    finally:
        torch.set_num_threads(threads)
    assert seen == [False, False, False, False, False]
    Simulation.from_config(torchfrac.compose([*relaxed, "time.t_end=9"]))
    assert seen[-1] is True


def test_the_kept_copy_is_not_the_callers():
    start_cache.clear()

    def double(x):
        return x * 2, {"n": 1}

    x = torch.ones(3, dtype=torch.float64)
    (y, info), how = start_file.relaxation(double, x, path=None)
    assert how == "computed"
    y += 5.0
    info["n"] = 7
    (y2, info2), how = start_file.relaxation(double, x, path=None)
    assert how == "memo" and torch.equal(y2, 2 * x) and info2 == {"n": 1}
    (_, _), how = start_file.relaxation(double, x + torch.tensor([0.0, 0.0, 1e-12], dtype=torch.float64), path=None)
    assert how == "computed"
    for _ in range(2):  # a function is not keyed: computed each time
        assert start_file.relaxation(lambda f: (f(), None), lambda: torch.zeros(1), path=None)[1] == "computed"
