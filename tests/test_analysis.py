"""torchfrac.analysis on synthetic datasets (numpy and xarray only)."""

import numpy as np
import xarray as xr

from torchfrac.analysis import fracture_energy, steady_fracture_energy


def gamma_true(v):
    return 1.0 + 0.2 * (v / 0.92) ** 4


def _dataset(t, v, G, G0):
    return xr.Dataset({"v": (("member", "time"), v), "G": (("member", "time"), G)},
                      coords={"time": t, "member": np.arange(v.shape[0]), "G0_over_Gamma0": ("member", G0)})


def test_fracture_energy_collapses_accelerating_members_on_one_curve_and_ignores_the_rest():
    """Three loads accelerate at different rates (different v(t)) along the same Gamma(v), with noise; after its
    maximum each member decelerates with another G (arrest), which must not enter the curve."""
    t = np.linspace(0.0, 200.0, 801)
    rng = np.random.default_rng(0)
    vs, Gs = [], []
    for rate, vmax in ((0.02, 0.95), (0.05, 0.97), (0.1, 0.99)):
        v = vmax * (1 - np.exp(-rate * t))
        G = gamma_true(v) * (1 + 0.01 * rng.standard_normal(t.size))
        fall = t > 150
        v[fall] = v[fall][0] * np.exp(-(t[fall] - 150) / 10)
        G[fall] = 0.5
        vs.append(v)
        Gs.append(G)
    G = np.array(Gs)
    G[0, :20] = np.nan  # J/v undefined at rest
    out = fracture_energy(_dataset(t, np.array(vs), G, np.array([2.0, 3.0, 4.0])))
    full = out.n_members.values == 3
    assert full.sum() > 20
    err = out.Gamma.values[full] / gamma_true(out.v.values[full]) - 1
    assert np.abs(err).max() < 0.01, np.abs(err).max()
    assert (out.Gamma_std.values[full] < 0.01 * out.Gamma.values[full] + 0.003).all()
    assert abs(float(out.Gamma_vc_over_Gamma0) - 1.2) < 0.01
    assert (out.pair_G.values > 0.6).all()  # no decelerating sample
    assert out.Gamma.attrs["units_scale"] == "Gamma_0" and out.v.attrs["units_scale"] == "c_s"


def test_fracture_energy_stops_each_member_at_reached_end():
    """A tip that meets the strip's end jumps (v spikes, G meaningless) while the run goes on for the others: the
    samples from the first flagged reached_end (or diverged) on are not pairs of the curve."""
    t = np.linspace(0.0, 100.0, 401)
    v = np.array([0.9 * (1 - np.exp(-r * t)) for r in (0.05, 0.03)])
    G = gamma_true(v)
    status = np.zeros(v.shape, dtype=np.int8)
    status[0, 200:] = 2  # reached_end at t = 50: afterwards its tip jumps to the end
    v[0, 200:] = 2.0
    G[0, 200:] = 10.0
    ds = _dataset(t, v, G, np.array([2.0, 3.0]))
    ds["status"] = (("member", "time"), status, {"flag_values": np.arange(5, dtype=np.int8),
                                                 "flag_meanings": "running arrested reached_end diverged tip_split"})
    out = fracture_energy(ds)
    first = out.pair_member.values == 0
    assert first.sum() > 100 and (out.pair_v.values[first] < 0.9).all() and (out.pair_G.values < 1.2).all()
    assert (out.pair_member.values == 1).sum() > 200


def test_steady_fracture_energy_takes_only_members_at_a_steady_speed():
    t = np.linspace(0.0, 100.0, 401)
    v = np.array([0.6 * (1 - np.exp(-t / 5)), 0.8 * (1 - np.exp(-t / 5)), 0.9 + 0.05 * np.sin(t)])
    out = steady_fracture_energy(_dataset(t, v, np.ones_like(v), np.array([1.05, 1.15, 1.3])))
    assert out.steady.values.tolist() == [True, True, False]
    assert np.allclose(out.v_ss.values[:2], [0.6, 0.8], atol=1e-3)
    assert np.allclose(out.Gamma.values[:2], [1.05, 1.15]) and np.isnan(out.Gamma.values[2])


def test_analysis_imports_no_solver_and_no_torch():
    import subprocess
    import sys

    code = ("import sys, torchfrac.analysis\n"
            "bad = [m for m in sys.modules if m == 'torch' or m.startswith(('torchfrac.model', 'torchfrac.simulation'))]\n"
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
