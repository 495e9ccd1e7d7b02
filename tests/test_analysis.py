"""torchfrac.analysis on synthetic datasets (numpy and xarray only)."""

import numpy as np
import xarray as xr

from torchfrac.analysis import crack_budget, fracture_energy, steady_fracture_energy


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


GAMMA0 = 2.8663  # Gamma_0 in e_c xi (the series' energies are in e_c xi^2)


def _treadmill(t, v, G0, band, D, F, W=100.0, tip_window=0.5):
    """A treadmill run's series: crack length d = t/2 (xi), a band of ``band`` Gamma_0 per unit length filling
    tip_window x W, dissipation ``D`` and growth of T + U ``F`` Gamma_0 per unit advance (per member), and the
    treadmill's exchange that closes the energy identity."""
    d = np.broadcast_to(0.5 * t, v.shape).copy()
    col = np.asarray
    dissipated = col(D)[:, None] * GAMMA0 * d
    kinetic = 10.0 + 0.25 * col(F)[:, None] * GAMMA0 * d
    elastic = 50.0 + 0.75 * col(F)[:, None] * GAMMA0 * d
    surface = np.broadcast_to(col(band)[:, None] * GAMMA0 * tip_window * W, v.shape).copy()
    ds = _dataset(t, v, np.ones_like(v), np.asarray(G0, dtype=float))
    for name, x in (("d", d), ("dissipated_energy", dissipated), ("kinetic_energy", kinetic),
                    ("elastic_energy", elastic), ("surface_energy", surface),
                    ("treadmill_energy", dissipated + kinetic + elastic - 60.0)):
        ds[name] = (("member", "time"), x)
    ds.attrs.update(geometry="treadmill", W=W, tip_window=tip_window)
    return ds


def test_crack_budget_splits_G0_into_the_cracks_take_the_fields_growth_and_the_ends():
    t = np.linspace(0.0, 100.0, 401)
    v = np.full((2, t.size), 0.9)
    ds = _treadmill(t, v, G0=[1.8, 2.6], band=[1.3, 1.07], D=[0.14, 0.11], F=[0.05, 0.95])
    out = crack_budget(ds)
    assert np.allclose(out.band.values, [1.3, 1.07]) and np.allclose(out.dissipation.values, [0.14, 0.11])
    assert np.allclose(out.taken.values, [1.44, 1.18])
    assert np.allclose(out.field_growth.values, [0.05, 0.95])
    assert np.allclose(out.inflow.values, [0.19, 1.06])
    assert np.allclose(out.ends.values, [1.8 - 0.19 - 1.3, 2.6 - 1.06 - 1.07])
    assert np.allclose(out.residual.values, 0.0, atol=1e-9)
    assert out.taken.attrs["units_scale"] == "Gamma_0" and "long_name" in out.ends.attrs


def test_crack_budget_outside_a_treadmill_has_the_surface_growth_and_no_field_terms():
    t = np.linspace(0.0, 100.0, 401)
    v = np.full((1, t.size), 0.5)
    ds = _treadmill(t, v, G0=[1.2], band=[1.0], D=[0.1], F=[0.0])
    ds["surface_energy"] = ds["surface_energy"] + 1.05 * GAMMA0 * ds["d"]  # the crack's band grows in a strip
    ds.attrs["geometry"] = "strip"
    out = crack_budget(ds)
    assert np.allclose(out.band.values, 1.05) and np.allclose(out.taken.values, 1.15)
    assert np.isnan(out.field_growth.values).all() and np.isnan(out.ends.values).all()
    assert not steady_fracture_energy(ds).steady.values.any()


def test_steady_fracture_energy_needs_a_steady_speed_and_steady_fields():
    """Gamma(v_ss) is what the crack takes (band + dissipation), not G0, and only where the window's T + U has
    stopped growing: a speed steady to 1 % with fields still growing by 0.37 G0 per unit advance (the H = 300
    xi fig4a crack) is not a steady state."""
    t = np.linspace(0.0, 100.0, 401)
    v = np.array([0.6 * (1 - np.exp(-t / 5)), 0.8 * (1 - np.exp(-t / 5)), 0.9 + 0.05 * np.sin(t),
                  0.95 * (1 - np.exp(-t / 5))])
    ds = _treadmill(t, v, G0=[1.05, 1.15, 1.3, 2.6], band=[1.0, 1.05, 1.1, 1.07], D=[0.03, 0.05, 0.1, 0.11],
                    F=[0.0, 0.02, 0.0, 0.95])
    out = steady_fracture_energy(ds)
    assert out.speed_steady.values.tolist() == [True, True, False, True]
    assert out.fields_steady.values.tolist() == [True, True, True, False]
    assert out.steady.values.tolist() == [True, True, False, False]
    assert np.allclose(out.v_ss.values[[0, 1, 3]], [0.6, 0.8, 0.95], atol=1e-3)
    assert np.allclose(out.Gamma.values[:2], [1.03, 1.10]) and np.isnan(out.Gamma.values[2:]).all()
    assert np.allclose(out.taken.values, [1.03, 1.10, 1.2, 1.18])
    assert np.allclose(out.field_growth.values[3], 0.95)
    bare = _dataset(t, v, np.ones_like(v), np.array([1.05, 1.15, 1.3, 2.6]))  # no energy series: cannot tell
    assert not steady_fracture_energy(bare).steady.values.any()


def test_analysis_imports_no_solver_and_no_torch():
    import subprocess
    import sys

    code = ("import sys, torchfrac.analysis\n"
            "bad = [m for m in sys.modules if m == 'torch' or m.startswith(('torchfrac.model', 'torchfrac.simulation'))]\n"
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_crack_budget_between_two_times_reads_that_span_only():
    """The dissipation per unit advance doubles at t = 50 tau: the last 30 % and the span t = 60-90 read the new
    rate, the span t = 10-40 the old one."""
    t = np.linspace(0.0, 100.0, 401)
    v = np.full((1, t.size), 0.9)
    ds = _treadmill(t, v, G0=[1.8], band=[1.1], D=[0.1], F=[0.0])
    d = ds["d"].values
    ds["dissipated_energy"] = (("member", "time"), GAMMA0 * np.where(d <= 25.0, 0.1 * d, 2.5 + 0.2 * (d - 25.0)))
    assert np.allclose(crack_budget(ds).dissipation.values, 0.2)
    assert np.allclose(crack_budget(ds, between=(60.0, 90.0)).dissipation.values, 0.2)
    early = crack_budget(ds, between=(10.0, 40.0))
    assert np.allclose(early.dissipation.values, 0.1) and np.allclose(early.taken.values, 1.2)
    assert "t = 10-40 tau" in early.taken.attrs["long_name"]
