"""torchfrac.analysis.wake: the broken band behind the tip, read from a phi field."""

import numpy as np
import pytest
import xarray as xr

from torchfrac.analysis.wake import (
    band_energy,
    band_profile,
    opening_profile,
    snapshot_openings,
    snapshot_profiles,
    widening,
)

DX = 0.2


def _field(tip: float = 50.0, branch_at: float | None = 21.0, offset: float = 0.0) -> xr.DataArray:
    """A band of 5 broken rows (|y| < 0.6 xi) from x = 0 to the tip, and a side branch 2 xi wide reaching
    y = 6 xi at ``branch_at``; x in the material frame (window ``offset`` added)."""
    x = np.arange(301) * DX + offset
    y = (np.arange(101) - 50) * DX
    phi = np.ones((y.size, x.size))
    phi[np.ix_(np.abs(y) < 0.6, x < tip + offset)] = 0.0
    if branch_at is not None:
        cols = (x >= branch_at + offset) & (x < branch_at + offset + 2.0)
        phi[np.ix_((y >= 0) & (y <= 6.0 + 1e-9), cols)] = 0.0
    return xr.DataArray(phi, dims=("y", "x"), coords={"y": y, "x": x})


def test_band_profile_reads_the_band_width_and_a_side_branch_span():
    prof = band_profile(_field(), tip_x=50.0, bin_xi=10.0)
    assert prof["behind"].values.tolist() == [5.0, 15.0, 25.0, 35.0, 45.0]
    np.testing.assert_allclose(prof["band_width"].values, 1.0)  # 5 rows of 0.2 xi; the branch is 2 of 50 columns
    np.testing.assert_allclose(prof["band_span"].values, [0.5, 0.5, 3.3, 0.5, 0.5])  # (6 + 0.4 + 0.2) / 2
    assert prof["band_width"].attrs["units_scale"] == "xi" and prof["behind"].attrs["long_name"].endswith("of xi")
    # nothing ahead of the tip counts, and behind_max cuts the bins
    assert band_profile(_field(), tip_x=50.0, bin_xi=10.0, behind_max=20.0)["behind"].values.tolist() == [5.0, 15.0]
    with pytest.raises(ValueError, match="dims"):
        band_profile(_field().expand_dims("member"), tip_x=50.0)


def test_snapshot_profiles_place_each_snapshot_in_the_material_frame():
    """Two snapshots of a treadmill run: the window moved 10 xi between them, the tip with it (tip_x in the
    material frame from the series); the branch, fixed in the material, is found at its distance behind the tip."""
    a, b = _field(tip=50.0, branch_at=21.0), _field(tip=50.0, branch_at=11.0, offset=10.0)
    phi = np.stack([a.values, b.values])[:, None]  # on the window's nodes: b's x less its offset
    x = a["x"].values
    ds = xr.Dataset(
        {"phi": (("snapshot_time", "member", "y", "x"), phi),
         "tip_x": (("time", "member"), np.array([[50.0], [55.0], [60.0]]))},
        coords={"time": [0.0, 5.0, 10.0], "snapshot_time": [0.0, 10.0], "y": a["y"].values, "x": x,
                "snapshot_window_offset": (("snapshot_time", "member"), [[0.0], [10.0]])})
    prof = snapshot_profiles(ds, bin_xi=10.0)
    assert prof.sizes == {"snapshot_time": 2, "behind": 5}
    np.testing.assert_allclose(prof["band_span"].sel(snapshot_time=0.0).values, [0.5, 0.5, 3.3, 0.5, 0.5])
    np.testing.assert_allclose(prof["band_span"].sel(snapshot_time=10.0).values, [0.5, 0.5, 0.5, 3.3, 0.5])
    with pytest.raises(ValueError, match="snapshots"):
        snapshot_profiles(ds.drop_vars("phi"))


def _opened(tip: float, bump_at: float, offset: float = 0.0, eps_h: float = 4.0) -> np.ndarray:
    """uy of a crack along y = 0 up to ``tip`` whose halves stand eps_h / 2 apart from the middle, with an opening
    bump of 3 xi (Gaussian, 2 xi wide) at ``bump_at`` xi behind the tip; x in the window (``offset`` off the
    material frame)."""
    x = np.arange(301) * DX + offset
    y = (np.arange(101) - 50) * DX
    half = eps_h / 2 + 1.5 * np.exp(-(((tip - x) - bump_at) / 2.0) ** 2)
    return np.sign(y)[:, None] * np.where(x < tip, half, 0.0)[None, :]


def test_the_opening_behind_the_tip_and_its_peak_per_snapshot_in_the_material_frame():
    """opening_profile reads uy(+gauge) - uy(-gauge) behind the tip; snapshot_openings finds each snapshot's
    peak at its distance behind the tip (the window moved 10 xi and the bump with the tip) and its overshoot
    over eps_yy H."""
    a = xr.DataArray(_opened(50.0, 12.0), dims=("y", "x"),
                     coords={"y": (np.arange(101) - 50) * DX, "x": np.arange(301) * DX})
    op = opening_profile(a, 50.0, gauge=5.0)
    assert op["behind"].values[0] == pytest.approx(0.0, abs=1e-9) and np.all(np.diff(op["behind"].values) > 0)
    assert float(op.sel(behind=12.0, method="nearest")) == pytest.approx(7.0, abs=1e-6)
    assert float(op.sel(behind=40.0, method="nearest")) == pytest.approx(4.0, abs=1e-3)
    with pytest.raises(ValueError, match="gauge"):
        opening_profile(a, 50.0, gauge=20.0)
    uy = np.stack([_opened(50.0, 12.0), _opened(50.0, 20.0)])[:, None]  # the second window 10 xi on
    ds = xr.Dataset(
        {"uy": (("snapshot_time", "member", "y", "x"), uy), "phi": (("snapshot_time", "member", "y", "x"),
                                                                   np.ones_like(uy)),
         "tip_x": (("time", "member"), np.array([[50.0], [55.0], [60.0]]))},
        coords={"time": [0.0, 5.0, 10.0], "snapshot_time": [0.0, 10.0], "y": (np.arange(101) - 50) * DX,
                "x": np.arange(301) * DX, "eps_yy": ("member", [0.04]),
                "snapshot_window_offset": (("snapshot_time", "member"), [[0.0], [10.0]])}, attrs={"H": 100.0})
    out = snapshot_openings(ds, gauge=5.0)
    np.testing.assert_allclose(out["peak_behind"].values, [12.0, 20.0], atol=DX)
    np.testing.assert_allclose(out["peak_opening"].values, 7.0, atol=1e-3)
    np.testing.assert_allclose(out["overshoot"].values, 7.0 / 4.0, atol=1e-3)
    assert out["peak_opening"].attrs["units_scale"] == "xi"
    with pytest.raises(ValueError, match="uy"):
        snapshot_openings(ds.drop_vars("uy"))


def test_wake_script_reads_a_checkpoint_and_a_runs_snapshots(tmp_path, capsys):
    """scripts/studies/wake.py on a tiny run: its checkpoint and its run.nc snapshots give the same band (the
    last snapshot is the checkpoint's state), printed and drawn."""
    from helpers import load_script

    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    cfg = compose(["experiment=griffith", "load.G0_over_Gamma0=1.5", "time.t_end=2", "output.interval=0.25", "output.checkpoint_interval=1",
                   "output.snapshot_interval=1", "output.plot=false", "output.progress=false",
                   f"output.path={tmp_path / 'run.nc'}"])
    Simulation.from_config(cfg).run()
    wake = load_script("wake")
    assert wake.main([str(tmp_path), str(tmp_path / "run.nc"), "--bin", "2", "--behind", "6",
                      "--png", str(tmp_path / "wake.png")]) == 0
    out = capsys.readouterr().out
    blocks = [b for b in out.split("\n") if "tip at x" in b]
    assert len(blocks) == 3 and blocks[0].split(" t = ")[1] == blocks[2].split(" t = ")[1]  # checkpoint, t = 1, 2
    assert (tmp_path / "wake.png").stat().st_size > 1000
    assert wake.main([str(tmp_path / "run.nc"), "--times", "2"]) == 0
    times = [b.split(" t = ")[1].split(" tau")[0] for b in capsys.readouterr().out.split("\n") if "tip at x" in b]
    assert times == ["2"], times
    assert wake.main([str(tmp_path / "run.nc"), "--times", "0.9", "7"]) == 0  # the nearest field to each
    times = [b.split(" t = ")[1].split(" tau")[0] for b in capsys.readouterr().out.split("\n") if "tip at x" in b]
    assert times == ["1", "2"], times
    # a snapshot stream (run.snapshots.partial.nc: fields and window offset, no series) places its tip from phi
    with xr.open_dataset(tmp_path / "run.nc") as ds:
        stream = xr.Dataset({"phi": ds["phi"], "window_offset": ds["snapshot_window_offset"].variable},
                            coords={"snapshot_time": ds["snapshot_time"], "x": ds["x"], "y": ds["y"]})
        stream.to_netcdf(tmp_path / "run.snapshots.partial.nc")
        ((_, t0, tip0, _), *_) = wake.fields(tmp_path / "run.nc", 0)
    ((_, t1, tip1, _), *_) = wake.fields(tmp_path / "run.snapshots.partial.nc", 0)
    assert t1 == t0 and abs(tip1 - tip0) <= 2 * float(cfg.grid.dx)
    capsys.readouterr()
    assert wake.main([str(tmp_path / "run.nc"), "--opening", "--times", "2"]) == 0  # its uy snapshots
    rows = [r.split() for r in capsys.readouterr().out.split("\n")[1:] if r.strip()]
    assert len(rows) == 1 and float(rows[0][0]) == 2.0 and float(rows[0][3]) > 0  # t, peak, behind, overshoot
    assert wake.main([str(tmp_path / "run.nc"), "--opening", "--png", str(tmp_path / "opening.png")]) == 0
    assert (tmp_path / "opening.png").stat().st_size > 1000
    # a raw stream has no eps_yy and no H: the relaxed opening comes from its stored config and its height, as
    # the run computed it
    from torchfrac.analysis.wake import static_opening

    with xr.open_dataset(tmp_path / "run.nc") as ds:
        raw = xr.Dataset({"phi": ds["phi"], "uy": ds["uy"]}, coords={"x": ds["x"], "y": ds["y"]},
                         attrs={"config": ds.attrs["config"]})
        assert static_opening(raw) == pytest.approx(static_opening(ds), rel=1e-9)
        assert static_opening(ds) == pytest.approx(float(ds["eps_yy"].values[0]) * float(ds.attrs["H"]))
    raw.attrs = {}
    assert np.isnan(static_opening(raw))
    with pytest.raises(SystemExit, match="uy"):
        wake.main([str(tmp_path / "run.snapshots.partial.nc"), "--opening"])  # the stream above kept phi only


def test_widening_dates_the_rise_of_the_bands_surface_energy():
    """A treadmill series whose window surface energy is one band's (1.05 Gamma_0 per unit length) for the
    first 60 samples, then rises by 0.01 per sample: the widening (+0.05) is dated at the sixth sample of the
    rise; a plain strip has no fixed crack length in its window, so NaN."""
    from torchfrac.derived import GAMMA0_OVER_ECXI

    t = np.arange(100.0) * 10
    per_length = np.where(np.arange(100) < 60, 1.05, 1.05 + 0.01 * (np.arange(100) - 59))
    L = 0.5 * 300.0
    ds = xr.Dataset({"surface_energy": (("member", "time"), (per_length * GAMMA0_OVER_ECXI * L)[None]),
                     "d": (("member", "time"), (0.25 * t)[None])},
                    coords={"member": [0], "time": t}, attrs={"geometry": "treadmill", "tip_window": 0.5, "W": 300.0})
    np.testing.assert_allclose(band_energy(ds).values[0], per_length)
    w = widening(ds)
    assert float(w["band_early"][0]) == pytest.approx(1.05) and float(w["band_max"][0]) == pytest.approx(1.45)
    assert float(w["widening_time"][0]) == 650.0 and float(w["widening_d"][0]) == 162.5
    assert w["widening_time"].attrs["units_scale"] == "tau"
    assert np.isnan(widening(ds.assign_attrs(geometry="strip"))["widening_time"][0])
