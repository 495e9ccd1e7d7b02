"""torchfrac.analysis.oscillations and .regime on synthetic tip tracks shaped like a solver's run.nc."""

import numpy as np
import pytest
import xarray as xr

from torchfrac.analysis import REGIMES, analyse_run, analyse_until, ensemble, oscillations, regime
from torchfrac.output.netcdf import write_netcdf

N = 1600
T = np.arange(N, dtype=np.float64)
MEANINGS5 = "running arrested reached_end diverged tip_split"
MEANINGS4 = "running arrested reached_end diverged"


def speed(t, v0=0.18, dv=0.12, t_acc=400.0):
    """Accelerating crack speed (xi / tau): x(t) is not uniform in t."""
    return v0 + dv * (1 - np.exp(-t / t_acc))


def x_of_t(t, **kw):
    v = speed(t, **kw)
    return np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])


def envelope(x, a_sat=2.5, x_start=50.0, growth=0.06, a0=0.01):
    """Amplitude (xi) growing exponentially from a0 at x_start, saturating at a_sat (logistic)."""
    return np.where(x > x_start, a_sat / (1 + (a_sat / a0 - 1) * np.exp(-growth * (x - x_start))), 0.0)


def path_y(x, lam=30.0, drift=0.003, **env_kw):
    """y(x) (xi): a slow drift plus a sinusoid of wavelength lam (xi, a number or a function of x)."""
    xx = np.linspace(0.0, x.max() + 1.0, 20001)
    lx = lam(0.5 * (xx[1:] + xx[:-1])) if callable(lam) else np.full(xx.size - 1, lam)
    phase = np.interp(x, xx, np.concatenate([[0.0], np.cumsum(np.diff(xx) / lx)]))
    return drift * x + 0.5 * np.sin(2 * np.pi * x / 800) + envelope(x, **env_kw) * np.sin(2 * np.pi * phase)


def track(x, y, seed=0, noise=0.03):
    """The series a tracker would write: noisy tip_x, tip_y (xi), d summed from them, vx, vy, v (c_s)."""
    rng = np.random.default_rng(seed)
    xn = x + 0.01 * rng.standard_normal(x.size)
    yn = y + noise * rng.standard_normal(y.size)
    vx, vy = np.gradient(xn, T), np.gradient(yn, T)
    d = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xn), np.diff(yn)))])
    return {"tip_x": xn, "tip_y": yn, "d": d, "vx": vx, "vy": vy, "v": np.hypot(vx, vy)}


def dataset(tracks, status=None, meanings=MEANINGS5, branches=None, diverged_time=None):
    """A (member, time) Dataset like the solver's, with flag attributes on status (none when meanings is None)."""
    data = {k: (("member", "time"), np.array([tr[k] for tr in tracks])) for k in tracks[0]}
    st = np.zeros((len(tracks), N), dtype=np.int8) if status is None else np.asarray(status, dtype=np.int8)
    flags = {} if meanings is None else {"flag_values": np.arange(len(meanings.split()), dtype=np.int8),
                                         "flag_meanings": meanings}
    data["status"] = (("member", "time"), st, flags)
    if branches is not None:
        data["branches"] = (("member", "time"), np.asarray(branches, dtype=np.float64))
    if diverged_time is not None:
        data["diverged_time"] = ("member", np.asarray(diverged_time, dtype=np.float64))
    coords = {"time": T, "member": np.arange(len(tracks)),
              "G0_over_Gamma0": ("member", 1.0 + 0.1 * np.arange(len(tracks)))}
    return xr.Dataset(data, coords=coords)


def true_onset(ds, m, x, thr, **env_kw):
    """(d, t, v) where the envelope first reaches the threshold thr (xi): the onset the definition aims at."""
    t_on = np.interp(x[np.argmax(envelope(x, **env_kw) >= thr)], x, T)
    return float(np.interp(t_on, T, ds.d.values[m])), t_on, float(speed(t_on))


def test_growing_then_saturated_oscillation_gives_its_amplitude_wavelength_and_onset():
    """Exponential growth from 0.01 xi to 2.5 xi, lambda = 30 xi, sample noise 0.03 xi, an accelerating crack and
    a slow drift of y: A_sat and lambda_sat within 2 %, the onset within a wavelength, v_c the speed there."""
    x = x_of_t(T)
    ds = dataset([track(x, path_y(x))])
    out = oscillations(ds)
    o = out.isel(member=0)
    assert abs(float(o.amplitude_sat) / 2.5 - 1) < 0.02 and abs(float(o.wavelength_sat) / 30 - 1) < 0.02
    assert 0 < float(o.amplitude_sat_std) < 0.05 and 0 < float(o.wavelength_sat_std) < 0.6
    thr = float(o.onset_threshold)
    assert abs(thr - 0.25) < 0.01  # max(0.2 xi, 0.1 A_sat)
    d_on, t_on, v_on = true_onset(ds, 0, x, thr)
    assert abs(float(o.onset_d) - d_on) < 30 and abs(float(o.onset_d) - d_on) <= float(o.onset_d_err)
    assert 10 < float(o.onset_d_err) < 20  # half a wavelength
    assert abs(float(o.onset_time) - t_on) < 30 / speed(t_on)
    assert abs(float(o.v_c) - float(speed(o.onset_time.values))) < 0.01 and abs(float(o.v_c) - v_on) < 0.01
    assert 40 < float(o.onset_time_err) < 75  # half a period: 15 xi at 0.27 xi/tau
    assert abs(float(o.onset_d_err) / float(o.onset_time_err) - float(speed(o.onset_time.values))) < 0.02
    assert 0 < float(o.v_c_err) < 0.012  # the tracker's sample noise only: the speed is smooth here
    assert int(o.n_cycles) >= 8
    amp = o.amplitude.values
    before = T < float(o.onset_time)
    assert np.isnan(amp[before]).all() and np.isnan(o.wavelength.values[before]).all()
    late = np.isfinite(amp) & (x > 300)
    assert late.sum() > 400 and np.abs(amp[late] / 2.5 - 1).max() < 0.03
    for name, var in out.data_vars.items():
        assert var.attrs["units"] and var.attrs["long_name"], name


def test_v_c_err_measures_a_speed_that_swings_around_the_onset():
    """v swinging by 0.03 (period 60 tau, about the path's) on top of the accelerating speed: v_c_err is the
    swing's standard deviation over the onset half-cycle, 0.03/sqrt(2) with the sample noise added, and covers
    the distance of v_c from the speed at the onset sample."""
    v = speed(T) + 0.03 * np.sin(2 * np.pi * T / 60.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(T))])
    o = oscillations(dataset([track(x, path_y(x))])).isel(member=0)
    assert abs(float(o.v_c_err) - np.hypot(0.03 / np.sqrt(2), 0.008)) < 0.004
    i0 = int(np.searchsorted(T, float(o.onset_time)))
    assert abs(float(o.v_c) - v[i0]) <= float(o.v_c_err)


def test_a_slowly_varying_wavelength_is_followed():
    """lambda from 25 to 40 xi along the path: within 4 % at every sample from a wavelength after the onset on,
    12 % before (there the extrema of the small growing sinusoid are displaced by the growth and the drift)."""
    x = x_of_t(T)

    def lam(s):
        return 25.0 + 15.0 * s / 450.0

    out = oscillations(dataset([track(x, path_y(x, lam=lam), seed=1)])).isel(member=0)
    w = out.wavelength.values
    ok = np.isfinite(w)
    later = ok & (x > np.interp(float(out.onset_time), T, x) + lam(x[-1]))
    assert ok.sum() > 1000 and later.sum() > 900
    err = np.abs(w / lam(x) - 1)
    assert err[later].max() < 0.04 and err[ok].max() < 0.12
    assert abs(float(out.wavelength_sat) / lam(x[-1] - 1.5 * lam(x[-1])) - 1) < 0.03


def test_a_straight_noisy_drifting_path_is_straight_with_nan_oscillation_outputs():
    x = x_of_t(T)
    tracks = [track(x, path_y(x, a_sat=1e-9, a0=1e-12, drift=d), seed=s, noise=n)
              for s, (d, n) in enumerate([(0.003, 0.03), (-0.01, 0.05), (0.0, 0.01)])]
    ds = dataset(tracks, meanings=None)
    osc = oscillations(ds)
    assert (osc.n_cycles.values == 0).all()
    for name in ("onset_d", "onset_time", "v_c", "amplitude_sat", "wavelength_sat", "amplitude_sat_std",
                 "wavelength_sat_std", "onset_d_err", "onset_time_err", "v_c_err", "amplitude", "wavelength",
                 "mode_amplitude", "mode_wavelength"):  # noise makes no regular sub-threshold mode either
        assert np.isnan(osc[name].values).all(), name
    reg = regime(ds, osc)
    assert [REGIMES[c] for c in reg.regime.values] == ["straight"] * 3
    assert np.allclose(reg.regime_time.values, T[-1]) and np.allclose(reg.regime_d.values, ds.d.values[:, -1])


def test_a_steady_oscillation_below_the_onset_threshold_is_reported_as_the_straight_cracks_mode():
    """A straight crack with a steady 0.006 xi path oscillation of wavelength 13.4 xi under 1e-3 xi sample noise
    (fig4a_small_fine's ell0/xi = 0.58 member): mode_amplitude within 10 %, mode_wavelength within 3 % (signal/noise 6), over 10
    noise seeds; white noise alone (1e-3 to 0.03 xi, 20 seeds each) gives no mode; an oscillating member's
    mode is NaN (its saturation measures say it)."""
    x = x_of_t(T)
    steady = [track(x, 0.006 * np.sin(2 * np.pi * x / 13.4), seed=s, noise=1e-3) for s in range(10)]
    noise = [track(x, np.zeros(N), seed=s, noise=n) for n in (1e-3, 1e-2, 3e-2) for s in range(20)]
    ds = dataset(steady + noise + [track(x, path_y(x))])
    osc = oscillations(ds)
    reg = regime(ds, osc)
    assert all(REGIMES[c] == "straight" for c in reg.regime.values[:-1])
    assert np.abs(osc.mode_amplitude.values[:10] / 0.006 - 1).max() < 0.1
    assert np.abs(osc.mode_wavelength.values[:10] / 13.4 - 1).max() < 0.03
    assert (0 < osc.mode_wavelength_std.values[:10]).all() and (osc.mode_wavelength_std.values[:10] < 0.15 * 13.4).all()
    assert (osc.mode_amplitude_std.values[:10] < 1e-3).all()
    assert np.isnan(osc.mode_wavelength.values[10:]).all() and np.isnan(osc.mode_amplitude.values[10:]).all()
    assert float(osc.amplitude_sat[-1]) > 2.0
    assert osc.mode_wavelength.attrs["units_scale"] == "xi"
    assert "onset threshold" in osc.mode_amplitude.attrs["long_name"]
    assert np.isnan(oscillations(ds, mode_coherence=0.0).mode_wavelength.values).all()


def test_a_path_that_wanders_without_oscillating_is_straight_and_says_how_far_it_wandered():
    """Member 0: one sideways bump of 0.9 xi at x = 300 xi (no 4 half-cycles in a row: no onset); member 1: a
    straight noisy path; member 2: the bump too, but it reached the strip's end (status 2) at sample 1450 and the
    tip then jumps by 5 xi (the end, not the path); member 3 oscillates (its wander is its amplitude)."""
    x = x_of_t(T)
    bump = 0.9 * np.exp(-((x - 300.0) / 30.0) ** 2)
    tracks = [track(x, 0.02 + bump, seed=1), track(x, np.full(N, 0.02), seed=2), track(x, bump, seed=3),
              track(x, path_y(x, drift=0.0), seed=4)]
    tracks[2]["tip_y"][1450:] += 5.0
    status = np.zeros((4, N))
    status[2, 1450:] = 2
    ds = dataset(tracks, status=status)
    reg = regime(ds)
    assert [REGIMES[c] for c in reg.regime.values] == ["straight", "straight", "straight", "oscillating"]
    w = reg.path_wander.values
    assert abs(w[0] - 0.9) < 0.05 and w[1] < 0.1 and 2.5 < w[3] < 3.1  # noise floor 0.07; A 2.5 + meander 0.5
    at_bump = float(np.interp(300.0, x, ds.d.values[0]))
    assert abs(float(reg.path_wander_d[0]) - at_bump) < 5.0
    i_end = int(np.argmax(x > 300.0 + 60.0))
    assert i_end < 1450 and abs(w[2] - 0.9) < 0.05  # the jumps after reaching the end are not counted
    assert reg.wandered.values.tolist() == [1, 0, 1, 0]
    assert reg.path_wander.attrs["units_scale"] == "xi" and reg.wandered.attrs["flag_meanings"] == "no yes"
    assert regime(ds, wander_threshold=1.0).wandered.values.tolist() == [0, 0, 0, 0]


def test_a_forking_path_is_tip_split_at_the_fork_and_not_oscillating():
    """Member 0 oscillates, then forks at sample 1200: branches 1 -> 2 (after a one-sample glitch at 900) and
    tip_y jumps between the branches; member 1 runs straight until the solver flags tip_split (4) at 1000."""
    x = x_of_t(T)
    fork = 1200
    tr0 = track(x, path_y(x))
    rng = np.random.default_rng(5)
    tr0["tip_y"][fork:] += np.where(rng.random(N - fork) < 0.5, 3.0, -3.0)
    branches = np.ones((2, N))
    branches[0, 900] = 2.0
    branches[0, fork:] = 2.0
    branches[:, :3] = np.nan  # no crack yet
    status = np.zeros((2, N))
    status[1, 1000:] = 4
    ds = dataset([tr0, track(x, path_y(x, a_sat=1e-9, a0=1e-12), seed=2)], status=status, branches=branches)
    reg = regime(ds)
    assert [REGIMES[c] for c in reg.regime.values] == ["tip_split", "tip_split"]
    assert [n.decode() for n in reg.regime_name.values] == ["tip_split", "tip_split"]
    step = ds.d.values[0, fork + 1] - ds.d.values[0, fork]
    assert abs(float(reg.regime_d[0]) - ds.d.values[0, fork]) <= 2 * step
    assert float(reg.regime_time[0]) == fork and float(reg.regime_time[1]) == 1000
    assert reg.oscillated_before_split.values.tolist() == [1, 0]
    osc = oscillations(ds)  # measured on the path before the fork: the jumps make no oscillation
    assert abs(float(osc.amplitude_sat[0]) / 2.5 - 1) < 0.02
    assert np.isnan(osc.amplitude.values[0, fork:]).all()


def test_an_arrested_crack_a_crack_that_never_moved_and_diverged_members():
    """Status without flag attributes (the default order is assumed). Members 2-4 diverge at sample 1300: 2 after
    an oscillation onset, 3 on a straight path, 4 after its tip split at 1000 (the branch later runs off)."""
    x_stop = x_of_t(T, v0=0.3, dv=-0.3, t_acc=300.0)  # decelerates to rest, about 90 xi
    still = np.zeros(N)
    x = x_of_t(T)
    tracks = [track(x_stop, 0.01 * x_stop, seed=3), track(still, still, seed=4), track(x, path_y(x), seed=5),
              track(x, path_y(x, a_sat=1e-9, a0=1e-12), seed=6), track(x, path_y(x, a_sat=1e-9, a0=1e-12), seed=7)]
    status = np.zeros((5, N))
    status[0, 1400:] = 1  # arrested
    k = 1300
    status[2:, k:] = 3  # diverged
    for m in (2, 3, 4):
        for name in tracks[m]:
            tracks[m][name][k:] = np.nan
    branches = np.ones((5, N))
    branches[4, 1000:] = 2.0
    ds = dataset(tracks, status=status, meanings=None, branches=branches,
                 diverged_time=[np.nan, np.nan, k - 0.5, k - 0.5, k - 0.5])
    reg = regime(ds)
    assert [REGIMES[c] for c in reg.regime.values] == ["arrested", "arrested", "oscillating", "diverged", "tip_split"]
    assert reg.diverged_later.values.tolist() == [0, 0, 1, 0, 1]
    stop = int(reg.regime_time[0])
    assert 0.25 < np.hypot(*(ds[c].values[0, -1] - ds[c].values[0, stop] for c in ("tip_x", "tip_y"))) < 1.0
    assert float(reg.regime_v[0]) < 0.05  # at rest: the noise of the tracked speed
    assert float(reg.regime_time[1]) == 0
    assert float(reg.regime_time[3]) == k - 0.5 and float(reg.regime_d[3]) == ds.d.values[3, k - 1]
    assert float(reg.regime_time[4]) == 1000
    osc = oscillations(ds)  # the diverged member oscillated before: measured on its finite samples
    assert int(osc.n_cycles[2]) >= 5 and int(osc.n_cycles[0]) == 0
    assert float(reg.regime_time[2]) == float(osc.onset_time[2]) < k


def members_case():
    """Several oscillating members (different A_sat, lambda, onset, growth, speed, noise) and a straight one."""
    cases = [{"a_sat": 2.5, "lam": 30.0}, {"a_sat": 1.5, "lam": 20.0, "x_start": 120.0, "growth": 0.1},
             {"a_sat": 4.0, "lam": 40.0, "x_start": 20.0, "growth": 0.05}, {"a_sat": 1e-9, "a0": 1e-12}]
    speeds = [{}, {"v0": 0.22, "dv": 0.05}, {"v0": 0.2, "dv": 0.1, "t_acc": 200.0}, {}]
    xs = [x_of_t(T, **s) for s in speeds]
    tracks = [track(x, path_y(x, **c), seed=10 + i, noise=0.02 + 0.01 * i)
              for i, (x, c) in enumerate(zip(xs, cases, strict=True))]
    return dataset(tracks, meanings=MEANINGS4), cases, xs


def test_several_members_at_once_each_as_alone():
    ds, cases, xs = members_case()
    osc = oscillations(ds)
    for m, case in enumerate(cases[:3]):
        o = osc.isel(member=m)
        assert abs(float(o.amplitude_sat) / case["a_sat"] - 1) < 0.02, m
        assert abs(float(o.wavelength_sat) / case["lam"] - 1) < 0.02, m
        env_kw = {k: v for k, v in case.items() if k != "lam"}
        d_on, _, _ = true_onset(ds, m, xs[m], float(o.onset_threshold), **env_kw)
        assert abs(float(o.onset_d) - d_on) < case["lam"], m
        alone = oscillations(ds.isel(member=[m])).isel(member=0)
        assert float(alone.onset_d) == float(o.onset_d) and float(alone.amplitude_sat) == float(o.amplitude_sat)
    assert int(osc.n_cycles[3]) == 0
    reg = regime(ds, osc)
    assert [REGIMES[c] for c in reg.regime.values] == ["oscillating"] * 3 + ["straight"]
    assert np.array_equal(reg.regime_d.values[:3], osc.onset_d.values[:3])
    assert np.allclose(reg.G0_over_Gamma0.values, ds.G0_over_Gamma0.values)


def test_analyse_until_judges_the_members_on_the_window_only():
    """Cut at 1000 of 1600 samples: member 3 diverges at 1300 (status and diverged_time) and is straight in the
    window, while the oscillating members keep their onsets (each within the window), the stored analysis of the
    whole run is replaced and final_status is the status at the last sample kept."""
    ds, _, _ = members_case()
    status = np.zeros((4, N), dtype=np.int8)
    status[3, 1300:] = 3
    ds["status"] = (("member", "time"), status, ds.status.attrs)
    ds["diverged_time"] = ("member", np.array([np.nan, np.nan, np.nan, 1299.5]))
    ds["final_status"] = ("member", status[:, -1])
    whole = analyse_run(ds)
    assert REGIMES[int(whole.regime[3])] == "diverged"
    cut = analyse_until(whole, 1000.0)
    assert cut.sizes["time"] == 1001 and cut.attrs["analysed_until"] == "1000 tau"
    assert [REGIMES[c] for c in cut.regime.values] == ["oscillating"] * 3 + ["straight"]
    assert np.isnan(cut.diverged_time.values).all() and (cut.final_status.values == 0).all()
    assert np.array_equal(cut.onset_d.values[:3], whole.onset_d.values[:3])
    assert np.allclose(cut.regime_time.values[3], 1000.0)
    early = analyse_until(whole, 1400.0)
    assert REGIMES[int(early.regime[3])] == "diverged" and float(early.diverged_time[3]) == 1299.5


def test_analyse_run_round_trips_through_netcdf(tmp_path):
    ds, _, _ = members_case()
    out = analyse_run(ds)
    new = sorted(set(out.data_vars) - set(ds.data_vars))
    assert {"amplitude", "wavelength", "onset_d", "onset_d_err", "onset_time", "onset_time_err", "v_c", "v_c_err",
            "amplitude_sat",
            "wavelength_sat", "amplitude_sat_std", "wavelength_sat_std", "n_cycles", "regime", "regime_d",
            "regime_time", "regime_v", "oscillated_before_split", "diverged_later", "path_wander", "path_wander_d",
            "wandered", "mode_amplitude", "mode_amplitude_std", "mode_wavelength", "mode_wavelength_std"} <= set(new)
    assert all(out[n].dtype != object for n in out.variables)
    out.to_netcdf(tmp_path / "plain.nc")
    write_netcdf(out, tmp_path / "torchfrac.nc")  # the solver's writer: zlib, no fill value on integers
    for name in ("plain.nc", "torchfrac.nc"):
        check_round_trip(out, new, tmp_path / name)


def check_round_trip(out, new, path):
    with xr.open_dataset(path) as back:
        for name in new:
            assert back[name].attrs["units"] and back[name].attrs["long_name"], name
            if back[name].dtype.kind == "f":
                np.testing.assert_array_equal(back[name].values, out[name].values)
        assert back.regime.dtype == np.int8 and back.regime.attrs["flag_meanings"] == " ".join(REGIMES)
        assert back.regime.values.tolist() == [2, 2, 2, 1]
        assert [n.decode() if isinstance(n, bytes) else n for n in back.regime_name.values] == \
            ["oscillating"] * 3 + ["straight"]
        assert back.attrs["oscillations_n_sat"] == 3 and back.attrs["regime_min_travel"] == 1.0


def test_ensemble_counts_regimes_per_load_over_seeds_with_wilson_intervals_and_where_they_were_decided():
    """Six members: load 1.0 over seeds 0-2 (two oscillate, one runs straight), load 2.0 over seeds 0-2 (one
    forks, two oscillate). The groups are the loads; eps_yy differs per member but is derived, not a key."""
    x = x_of_t(T)
    fork = 1200
    tracks = [track(x, path_y(x, x_start=s), seed=20 + i) for i, s in enumerate((50.0, 90.0, 0.0, 70.0, 60.0, 80.0))]
    tracks[2] = track(x, path_y(x, a_sat=1e-9, a0=1e-12), seed=22)
    branches = np.ones((6, N))
    branches[3, fork:] = 2.0
    ds = dataset(tracks, branches=branches)
    ds = ds.assign_coords(G0_over_Gamma0=("member", [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]),
                          seed=("member", [0, 1, 2, 0, 1, 2]), eps_yy=("member", np.linspace(3, 4, 6)),
                          run_file=("member", np.array([f"run{i}.nc" for i in range(6)], dtype=object)),
                          time_t_end=("member", [1600.0, 1800.0] * 3), ell0_over_xi=("member", [np.nan] * 6),
                          solver_threads=("member", [np.nan, 1.0] * 3))
    ens = ensemble(ds)  # merge bookkeeping (run_file, t_end, solver keys) and a null key (NaN) split no group
    assert ens.G0_over_Gamma0.values.tolist() == [1.0, 2.0] and ens.n_members.values.tolist() == [3, 3]
    count = ens["count"].sel(regime=["straight", "oscillating", "tip_split"]).values
    assert count.tolist() == [[1, 2, 0], [0, 2, 1]]
    assert ens["count"].sum("regime").values.tolist() == [3, 3]
    frac = ens.fraction.sel(regime="oscillating").values
    low, high = ens.fraction_low.sel(regime="oscillating").values, ens.fraction_high.sel(regime="oscillating").values
    assert np.allclose(frac, 2 / 3) and (low < frac).all() and (frac < high).all()
    # Wilson at z = 1, k = 2 of n = 3: centre (2/3 + 1/6) / (4/3) = 0.625, half sqrt(2/27 + 1/36) / (4/3)
    half = np.sqrt(2 / 27 + 1 / 36) / (4 / 3)
    assert np.allclose(low, 0.625 - half) and np.allclose(high, 0.625 + half)
    none = ens.sel(regime="arrested")
    assert (none["count"] == 0).all() and (none.fraction_low == 0).all() and (none.fraction_high > 0.2).all()
    reg = regime(ds)
    osc1 = (reg.regime.values == REGIMES.index("oscillating")) & (ds.G0_over_Gamma0.values == 1.0)
    assert np.isclose(float(ens.d_mean.sel(group=0, regime="oscillating")), reg.regime_d.values[osc1].mean())
    assert np.isclose(float(ens.v_std.sel(group=0, regime="oscillating")), reg.regime_v.values[osc1].std(ddof=1))
    assert np.isclose(float(ens.time_mean.sel(group=1, regime="tip_split")), reg.regime_time.values[3])
    assert np.isnan(float(ens.time_std.sel(group=1, regime="tip_split")))  # one member: no spread
    by_seed = ensemble(ds, over="G0_over_Gamma0", by=["seed"])  # the same members grouped the other way
    assert by_seed.seed.values.tolist() == [0, 1, 2] and by_seed["count"].sum().item() == 6
    assert by_seed["count"].sel(group=2, regime=["straight", "oscillating"]).values.tolist() == [1, 1]
    stored = analyse_run(ds)  # a finished run's stored regime is used as it is
    assert ensemble(stored)["count"].equals(ens["count"])
    assert ens.fraction.attrs["units"] == "1" and ens.d_mean.attrs["units_scale"] == "xi"


def test_ensemble_over_a_key_the_run_lacks_says_which_keys_it_has():
    ds = dataset([track(x_of_t(T), np.zeros(N))])
    with pytest.raises(ValueError, match=r"'seed'.*G0_over_Gamma0"):
        ensemble(ds, over="seed")
