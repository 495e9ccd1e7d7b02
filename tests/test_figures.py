"""torchfrac.output.figures, `torchfrac figures` and `torchfrac phase-diagram` on small synthetic runs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure
from test_oscillations import N, T, path_y, track, x_of_t

from torchfrac.analysis import REGIMES, analyse_run
from torchfrac.output import RunRecord, build_dataset, write_netcdf
from torchfrac.output.figures import (
    FIGURES,
    WANDERED_LABEL,
    MissingData,
    draw_figures,
    figure_regime_map,
    members,
    onset_G,
    panel_4a,
    regime_table,
    wavelength_points,
)
from torchfrac.output.netcdf import MEMBER_ATTRS, OPTIONAL_SERIES, SERIES_ATTRS
from torchfrac.tools import phase_diagram as phase_diagram_tool

ROOT = Path(__file__).resolve().parent.parent
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SLOPE, INTERCEPT = 6.0, 20.0
"""The wavelength law of the synthetic oscillating members: lambda = SLOPE Gamma/mu + INTERCEPT (xi)."""


def wavelength_of(G: float, ell0: float) -> float:
    """lambda (xi) of a member with G = Gamma(v_c) (Gamma_0) and ell0 (xi)."""
    return SLOPE * G * ell0 + INTERCEPT


def run(tracks: list[dict[str, np.ndarray]], G0: list[float], ell0: list[float], attrs: dict[str, object],
        time: np.ndarray = T, snapshots: dict[str, np.ndarray] | None = None) -> xr.Dataset:
    """A run's Dataset (build_dataset) from per-member series (the others NaN) and parameters."""
    n = len(tracks)
    series = {name: np.full((n, time.size), np.nan) for name in SERIES_ATTRS if name not in OPTIONAL_SERIES}
    for name in {k for tr in tracks for k in tr}:
        series[name] = np.array([tr.get(name, np.full(time.size, np.nan)) for tr in tracks])
    params = {"G0_over_Gamma0": G0, "ell0_over_xi": ell0, "ec_over_mu": [0.5] * n, "beta": [0.28] * n,
              "seed": list(range(n)), "eps_yy": [0.1] * n}
    assert set(params) == set(MEMBER_ATTRS)
    record = RunRecord(time=time, members={k: np.asarray(v) for k, v in params.items()}, series=series,
                       status=np.zeros((n, time.size), dtype=np.int8), diverged_time=np.full(n, np.nan),
                       snapshots=snapshots, attrs=attrs)
    return build_dataset(record)


def oscillating(G: float, ell0: float, seed: int, dv: float = 0.12) -> dict[str, np.ndarray]:
    """A crack whose path oscillation grows and saturates at lambda = wavelength_of(G, ell0), G constant."""
    x = x_of_t(T, dv=dv)
    tr = track(x, path_y(x, lam=wavelength_of(G, ell0)), seed=seed, noise=0.01)
    return {**tr, "G": np.full(N, G), "branches": np.ones(N)}


def straight(G: float, seed: int) -> dict[str, np.ndarray]:
    x = x_of_t(T, dv=0.05)
    return {**track(x, path_y(x, a_sat=1e-9, a0=1e-12), seed=seed), "G": np.full(N, G), "branches": np.ones(N)}


def forked(G: float, seed: int, fork: int = 1200) -> dict[str, np.ndarray]:
    """Oscillating, then two branches from sample ``fork`` on (tip_y jumping between them)."""
    tr = oscillating(G, 0.29, seed)
    rng = np.random.default_rng(seed)
    tr["tip_y"][fork:] += np.where(rng.random(N - fork) < 0.5, 3.0, -3.0)
    tr["branches"][fork:] = 2.0
    return tr


def snapshots(ds_tracks: list[dict[str, np.ndarray]], times: np.ndarray, H: float, W: float,
              dx: float) -> dict[str, np.ndarray]:
    """Treadmill snapshots: the window centred on each member's tip, broken material along its path behind the
    tip, strain energy concentrated at the tip, a uniform stretch."""
    x = np.arange(0.0, W + dx / 2, dx)
    y = np.arange(-H / 2, H / 2 + dx / 2, dx)
    shape = (times.size, len(ds_tracks), y.size, x.size)
    phi, energy = np.ones(shape, np.float32), np.zeros(shape, np.float32)
    offset = np.zeros(shape[:2])
    for s, t in enumerate(times):
        for b, tr in enumerate(ds_tracks):
            tip_x, tip_y = np.interp(t, T, tr["tip_x"]), np.interp(t, T, tr["tip_y"])
            offset[s, b] = tip_x - W / 2
            xm = x + offset[s, b]
            path = np.interp(xm, tr["tip_x"], tr["tip_y"])
            broken = (np.abs(y[:, None] - path[None, :]) < 1.5) & (xm[None, :] < tip_x)
            phi[s, b][broken] = 0.0
            r2 = (xm[None, :] - tip_x) ** 2 + (y[:, None] - tip_y) ** 2
            energy[s, b] = 0.05 + 1.0 / (1.0 + r2 / 25.0)
    uy = np.broadcast_to(0.02 * y[None, None, :, None], shape).astype(np.float32)
    return {"time": times, "x": x, "y": y, "phi": phi, "strain_energy": energy, "ux": np.zeros(shape, np.float32),
            "uy": uy, "window_offset": offset}


H_A, H_B, H_C = 100.0, 50.0, 40.0
OSC_A = [(2.6, 0.29), (2.2, 0.58), (1.8, 1.45)]
"""(G = G0 / Gamma0, ell0 / xi) of the oscillating members of the H = 100 xi treadmill."""
OSC_B = (2.0, 1.0)


def treadmill_a() -> xr.Dataset:
    """H = 100 xi treadmill, analysed like a finished run: three oscillating members (different loads and ell0),
    one straight (G0 1.4), one forked (G0 3.0); snapshots."""
    tracks = [oscillating(g, e, seed=k, dv=0.08 + 0.02 * k) for k, (g, e) in enumerate(OSC_A)]
    tracks += [straight(1.4, 7), forked(3.0, 8)]
    attrs = {"geometry": "treadmill", "H": H_A, "W": 150.0, "dx": 2.0}
    shots = snapshots(tracks, np.array([500.0, 1000.0, 1500.0]), H_A, 150.0, 2.0)
    return analyse_run(run(tracks, [g for g, _ in OSC_A] + [1.4, 3.0], [e for _, e in OSC_A] + [0.29, 0.29],
                           attrs, snapshots=shots))


def treadmill_b() -> xr.Dataset:
    """H = 50 xi treadmill without the analysis variables: one oscillating, one straight member."""
    return run([oscillating(*OSC_B, seed=3), straight(1.4, 4)], [OSC_B[0], 1.4], [OSC_B[1], 1.0],
               {"geometry": "treadmill", "H": H_B, "W": 75.0, "dx": 1.0})


def gamma_of_v(v: np.ndarray) -> np.ndarray:
    """The synthetic Gamma(v) / Gamma_0 of the centred cracks: rising with v."""
    return 1.0 + 2.0 * v**2


def centred() -> xr.Dataset:
    """Centred cracks at G0 = 2, 3, 4 accelerating to different speeds, G = Gamma(v) on the way."""
    t = np.linspace(0.0, 100.0, 401)
    tracks = []
    for g0 in (2.0, 3.0, 4.0):
        v = (0.5 + 0.1 * g0) * (1.0 - np.exp(-t / 20.0))
        a = 4.0 + 2.0 * np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        tracks.append({"tip_x": 100.0 + a / 2, "tip_y": np.zeros_like(t), "d": a / 2 - 2.0, "v": v, "vx": v,
                       "vy": np.zeros_like(t), "G": gamma_of_v(v), "crack_length": a, "branches": np.ones_like(t)})
    return run(tracks, [2.0, 3.0, 4.0], [0.29] * 3, {"geometry": "centered", "H": H_C, "W": 200.0, "dx": 0.5}, time=t)


@pytest.fixture(scope="module")
def data() -> dict[str, xr.Dataset]:
    return {"a.nc": treadmill_a(), "b.nc": treadmill_b(), "c.nc": centred()}


def png_ok(path: Path) -> bool:
    data = path.read_bytes()
    return data.startswith(PNG_MAGIC) and len(data) > 10_000


def test_draw_figures_skips_what_the_data_cannot_give_and_says_why(data, tmp_path, caplog):
    """One H, no snapshots, no centred crack, one oscillating member: 2a, 4a, S2, S4 are skipped with the reason;
    a run without H gives only what needs no H (the regime map)."""
    skipped: dict[str, str] = {}
    with caplog.at_level("INFO", logger="torchfrac.output.figures"):
        written = draw_figures({"b.nc": data["b.nc"]}, tmp_path / "b", skipped)
    assert [p.stem for p in written] == ["fig2c", "fig2d", "fig3", "regime_map"]
    assert set(skipped) == {"fig4a", "figS4", "figS2", "fig2a"}
    assert "different ell0_over_xi" in skipped["fig4a"] and "got 1" in skipped["fig4a"]
    assert "centred crack" in skipped["figS4"] and "crack_length" in skipped["figS4"]
    assert "paths at >= 2 widths H" in skipped["figS2"] and "H = 50" in skipped["figS2"]
    assert "snapshots" in skipped["fig2a"] and "output.snapshot_interval" in skipped["fig2a"]
    assert all(f"skipped {name}: {reason}" in caplog.text for name, reason in skipped.items())
    with pytest.raises(MissingData, match="fig4a needs"):
        wavelength_points({"b.nc": data["b.nc"]})

    no_H = data["b.nc"].copy()
    del no_H.attrs["H"]
    skipped.clear()
    assert [p.stem for p in draw_figures([no_H], tmp_path / "noH", skipped)] == ["regime_map"]
    assert all("global attribute H" in skipped[name] for name in ("fig2c", "fig2d", "fig3", "figS2"))
    skipped.clear()
    assert [p.stem for p in draw_figures([data["c.nc"]], tmp_path / "c", skipped)] == ["figS4"]
    assert "strip or treadmill" in skipped["regime_map"] and "centred cracks are left out" in skipped["regime_map"]


def test_fig4a_fit_recovers_a_known_linear_wavelength_law(data):
    """lambda = 6 Gamma(v_c)/mu + 20 xi on four oscillating members with ell0/xi 0.29..1.45 (two H): Gamma(v_c)/mu
    = G ell0 exactly (G constant), the measured wavelength_sat and the fit's slope and intercept within 1 %; the
    straight member and the one that split are left out."""
    pts = wavelength_points(data)
    expected = [(g, e) for g, e in OSC_A] + [OSC_B]
    assert [(m.source, m.index) for m in pts.members] == [("a.nc", 0), ("a.nc", 1), ("a.nc", 2), ("b.nc", 0)]
    assert np.allclose(pts.gamma_over_mu, [g * e for g, e in expected], rtol=1e-12)
    assert np.allclose(pts.wavelength, [wavelength_of(g, e) for g, e in expected], rtol=0.01)
    assert (pts.wavelength_std >= 0).all() and (pts.wavelength_std < 1.0).all()
    fig_ax = Figure().subplots()
    slope, intercept = panel_4a(fig_ax, data)
    assert abs(slope / SLOPE - 1) < 0.01 and abs(intercept / INTERCEPT - 1) < 0.01
    assert any(f"{slope:.3g} Γ/μ + {intercept:.3g} ξ" in t.get_text() for t in fig_ax.get_legend().get_texts())


def test_onset_G_averages_G_over_the_samples_around_the_onset(data):
    """G rising linearly in time: the mean over the 5 samples centred on the onset is G at the onset sample."""
    ramp = data["a.nc"].copy()
    ramp["G"] = ramp["G"] + 0.001 * ramp["time"]
    ms = members({"a": ramp})
    i = int(np.argmin(np.abs(T - ms[0].value("onset_time"))))
    assert abs(onset_G(ms[0]) - (OSC_A[0][0] + 0.001 * T[i])) < 1e-9
    assert np.isnan(onset_G(ms[3]))  # the straight member: no onset


def test_regime_map_has_a_panel_per_H_and_the_table_every_member(data):
    fig = figure_regime_map(data)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["H = 50 ξ (treadmill, 2 members)", "H = 100 ξ (treadmill, 5 members)"]
    # the synthetic straight paths drift (0.003 xi per xi and a 0.5 xi meander): hollow, "path wandered"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [*REGIMES, WANDERED_LABEL]
    rows = regime_table(data).splitlines()[2:]
    assert len(rows) == 7  # the centred cracks are left out
    words = {(float(r.split()[0]), float(r.split()[1])): r.split()[3] for r in rows}
    assert words[(100.0, 3.0)] == "tip_split" and words[(100.0, 1.4)] == "straight"
    assert words[(100.0, 2.6)] == "oscillating" and words[(50.0, 2.0)] == "oscillating"
    wander = {(float(r.split()[0]), float(r.split()[1])): float(r.split()[7]) for r in rows}
    assert wander[(100.0, 1.4)] == pytest.approx(float(data["a.nc"].path_wander[3]), rel=1e-2)
    assert wander[(100.0, 1.4)] > 0.2 and "wander [xi]" in regime_table(data).splitlines()[0]
    straight_row = next(r for r in rows if r.split()[3] == "straight")
    assert straight_row.split()[8:10] == ["nan", "nan"]  # a drift and a meander are no regular mode
    moded = {"a.nc": data["a.nc"].copy()}
    moded["a.nc"]["mode_wavelength"] = moded["a.nc"]["mode_wavelength"].fillna(13.4)
    moded["a.nc"]["mode_amplitude"] = moded["a.nc"]["mode_amplitude"].fillna(0.006)
    row = next(r for r in regime_table(moded).splitlines()[2:] if r.split()[3] == "straight")
    assert row.split()[8:10] == ["13.40", "0.006"]
    on_line = {"a.nc": data["a.nc"].copy()}
    on_line["a.nc"]["wandered"] = on_line["a.nc"]["wandered"] * 0
    legend = figure_regime_map(on_line).legends[0].get_texts()
    assert [t.get_text() for t in legend] == list(REGIMES)


def script(name: str, *args: str | Path) -> subprocess.CompletedProcess[str]:
    """``torchfrac NAME ARGS`` (as ``python -m torchfrac.tools``, the console script's module)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "torchfrac.tools", name, *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=120, check=False)


def test_scripts_draw_every_figure_from_netcdf_files(data, tmp_path):
    """`torchfrac figures` on three files (an analysed treadmill with snapshots, one without the analysis variables at
    another H, centred cracks) writes all eight PNGs; `torchfrac phase-diagram` on a multirun directory of two H prints
    the table and draws the map."""
    for name, ds in data.items():
        write_netcdf(ds, tmp_path / name)
    for job, name in enumerate(("a.nc", "b.nc")):
        (tmp_path / "multirun" / str(job)).mkdir(parents=True)
        (tmp_path / "multirun" / str(job) / "run.nc").symlink_to(tmp_path / name)
    r = script("figures", *(tmp_path / name for name in data), "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    wrote = [Path(line.split()[1]) for line in r.stdout.splitlines() if line.startswith("wrote ")]
    assert [p.name for p in wrote] == [f"{name}.png" for name in FIGURES] and len(wrote) == 8
    assert all(png_ok(p) for p in wrote) and "skipped" not in r.stdout

    r = script("phase-diagram", tmp_path / "multirun", "-o", tmp_path / "map" / "regime_map.png")
    assert r.returncode == 0, r.stderr
    assert "regime_v [c_s]" in r.stdout and r.stdout.count("oscillating") == 4 and "tip_split" in r.stdout
    assert "wrote" in r.stdout and png_ok(tmp_path / "map" / "regime_map.png")
    assert phase_diagram_tool.main([str(tmp_path / "missing")]) == 2


def test_figures_imports_no_torch():
    code = "import sys, torchfrac.output.figures\nassert 'torch' not in sys.modules\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr


def test_phase_diagram_t1_judges_every_run_on_the_same_time_span(data, tmp_path, capsys):
    """--t1 1100 tau: the member that forks at t = 1200 tau is oscillating there (its onset comes first), the
    others keep their regimes; --t1 past the end changes nothing."""
    write_netcdf(data["a.nc"], tmp_path / "a.nc")
    pd = phase_diagram_tool

    def rows(*args: str) -> dict[float, str]:
        assert pd.main([str(tmp_path / "a.nc"), "-o", str(tmp_path / "map.png"), *args]) == 0
        out = capsys.readouterr().out
        table = [line.split() for line in out.splitlines()[2:] if line.startswith(" ")]
        return {float(r[1]): r[3] for r in table}

    whole = rows()
    assert whole[3.0] == "tip_split"
    cut = rows("--t1", "1100")
    assert cut[3.0] == "oscillating"
    assert {g: w for g, w in cut.items() if g != 3.0} == {g: w for g, w in whole.items() if g != 3.0}
    assert rows("--t1", "5000") == whole
