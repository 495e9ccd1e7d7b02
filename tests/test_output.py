"""Tests of torchfrac.output: netCDF layout and round trip, plots, summary table."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
import yaml

from torchfrac.analysis import analyse_run
from torchfrac.output import (
    STATUS_MEANINGS,
    RunRecord,
    build_dataset,
    plot_run,
    summary_table,
    write_netcdf,
)
from torchfrac.output.netcdf import SERIES_ATTRS
from torchfrac.output.summary import COLUMNS, release_samples
from torchfrac.units import SCALES

B, T, S, NY, NX = 2, 20, 3, 12, 20
DIVERGE_AT = T // 2
CONFIG = {"grid": {"nx": NX, "ny": NY, "dx": 0.5}, "members": [{"G0_over_Gamma0": 2.6}]}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_record(with_snapshots: bool = True) -> RunRecord:
    """Synthetic run: member 0 keeps running, member 1 diverges halfway (NaN after)."""
    rng = np.random.default_rng(0)
    time = np.linspace(0.0, 19.0, T)
    series = {name: rng.normal(size=(B, T)) for name in SERIES_ATTRS}
    series["tip_x"] = np.stack([10.0 + 0.5 * time, 10.0 + 0.4 * time])
    series["v"] = np.abs(series["v"])
    status = np.zeros((B, T), dtype=np.int8)
    status[1, DIVERGE_AT:] = 3
    for values in series.values():
        values[1, DIVERGE_AT:] = np.nan
    snapshots = None
    if with_snapshots:
        y = np.arange(NY) * 0.5 - 3.0
        x = np.arange(NX) * 0.5
        fields = {
            name: rng.random((S, B, NY, NX)).astype(np.float32)
            for name in ("phi", "strain_energy", "ux", "uy")
        }
        fields["ux"] *= 0.1
        fields["uy"] *= 0.1
        fields["ux"][-1, 1] = np.nan
        snapshots = {"time": np.array([0.0, 9.0, 18.0]), "x": x, "y": y, **fields}
    return RunRecord(
        time=time,
        members={
            "G0_over_Gamma0": np.array([2.6, 3.0]),
            "ell0_over_xi": np.array([0.29, 0.35]),
            "ec_over_mu": np.array([0.5, 0.5]),
            "beta": np.array([1.0, 1.0]),
            "seed": np.array([1, 2]),
            "eps_yy": np.array([0.1, 0.12]),
        },
        series=series,
        status=status,
        diverged_time=np.array([np.nan, time[DIVERGE_AT]]),
        snapshots=snapshots,
        config_yaml=yaml.safe_dump(CONFIG),
        attrs={
            "dx": 0.5,
            "nx": NX,
            "ny": NY,
            "elasticity": "neo_hookean",
            "command": "x y",
        },
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunRecord, Path]:
    record = make_record()
    path = tmp_path_factory.mktemp("nc") / "sub" / "run.nc"
    assert write_netcdf(build_dataset(record), path) == path
    return record, path


def test_round_trip(written: tuple[RunRecord, Path]) -> None:
    record, path = written
    assert [p.name for p in path.parent.iterdir()] == ["run.nc"]
    with xr.open_dataset(path) as ds:
        ds.load()
    assert ds.sizes == {"member": B, "time": T, "snapshot_time": S, "y": NY, "x": NX}
    np.testing.assert_array_equal(ds["member"], np.arange(B))
    np.testing.assert_array_equal(ds["time"], record.time)
    for name, values in record.members.items():
        assert ds[name].dims == ("member",)
        np.testing.assert_array_equal(ds[name], values)
    for name, values in record.series.items():
        assert ds[name].dims == ("member", "time")
        np.testing.assert_array_equal(ds[name], values)
    assert np.isnan(ds["v"][1, DIVERGE_AT:]).all()
    np.testing.assert_array_equal(ds["diverged_time"], record.diverged_time)
    assert record.snapshots is not None
    for name in ("phi", "strain_energy", "ux", "uy"):
        assert ds[name].dims == ("snapshot_time", "member", "y", "x")
        assert ds[name].dtype == np.float32
        np.testing.assert_array_equal(ds[name], record.snapshots[name])
    np.testing.assert_array_equal(ds["x"], record.snapshots["x"])
    np.testing.assert_array_equal(ds["snapshot_time"], record.snapshots["time"])


def test_units_and_long_names(written: tuple[RunRecord, Path]) -> None:
    with xr.open_dataset(written[1]) as ds:
        for name, var in ds.variables.items():
            assert var.attrs.get("units"), name
            assert var.attrs.get("long_name"), name
            assert var.attrs["units"] == "1", name  # dimensionless (UDUNITS); the scale in units_scale
            if "units_scale" in var.attrs:
                assert var.attrs["long_name"].endswith(f"in units of {var.attrs['units_scale']} "
                                                       f"({SCALES[var.attrs['units_scale']]})"), name
        assert ds["v"].attrs["units_scale"] == "c_s"
        assert ds["total_energy"].attrs["units_scale"] == "e_c xi^2"
        assert ds["strain_energy"].attrs["units_scale"] == "mu"
        assert ds["time"].attrs["units_scale"] == "tau"
        assert "units_scale" not in ds["eps_yy"].attrs and "units_scale" not in ds["phi"].attrs


def test_global_attrs(written: tuple[RunRecord, Path]) -> None:
    record, path = written
    with xr.open_dataset(path) as ds:
        assert ds.attrs["Conventions"].startswith("CF-1")
        assert "torchfrac" in ds.attrs["source"]
        assert "created by torchfrac" in ds.attrs["history"]
        assert "10.1038/nphys4237" in ds.attrs["references"]
        assert "units_note" in ds.attrs
        assert yaml.safe_load(ds.attrs["config"]) == CONFIG
        for key, value in record.attrs.items():
            assert ds.attrs[key] == value


def test_compressed(written: tuple[RunRecord, Path]) -> None:
    with netCDF4.Dataset(written[1]) as nc:
        for name, var in nc.variables.items():
            assert var.filters()["zlib"], name


def test_status_flags(written: tuple[RunRecord, Path]) -> None:
    with xr.open_dataset(written[1]) as ds:
        for name in ("status", "final_status"):
            var = ds[name]
            assert var.dtype == np.int8, name
            assert var.attrs["flag_meanings"] == "running arrested reached_end diverged tip_split"
            np.testing.assert_array_equal(var.attrs["flag_values"], [0, 1, 2, 3, 4])
        np.testing.assert_array_equal(ds["final_status"], [0, 3])
        assert STATUS_MEANINGS[int(ds["final_status"][1])] == "diverged"


def test_without_snapshots(tmp_path: Path) -> None:
    path = write_netcdf(
        build_dataset(make_record(with_snapshots=False)), tmp_path / "r.nc"
    )
    with xr.open_dataset(path) as ds:
        assert set(ds.sizes) == {"member", "time"}
        assert "phi" not in ds


def test_bad_keys_rejected() -> None:
    record = make_record(with_snapshots=False)
    del record.series["v"]
    with pytest.raises(ValueError, match="series"):
        build_dataset(record)


@pytest.mark.parametrize("with_snapshots", [True, False])
def test_plot_run(tmp_path: Path, with_snapshots: bool) -> None:
    ds = build_dataset(make_record(with_snapshots))
    path = plot_run(ds, tmp_path / "fig" / "run.png")
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 1000


def test_summary_table() -> None:
    table = summary_table(build_dataset(make_record()))
    lines = table.splitlines()
    assert len(lines) == 2 + B
    assert "G0/Gamma0" in lines[0] and "status" in lines[0]
    assert set(lines[1]) == {"-"}
    assert lines[2].split()[0] == "0" and lines[2].split()[-2:] == ["running", "-"]
    assert lines[3].split()[0] == "1" and lines[3].split()[-2:] == ["diverged", "-"]
    with_regime = summary_table(analyse_run(build_dataset(make_record()))).splitlines()
    assert "regime" in with_regime[0] and with_regime[3].split()[-2:] == ["diverged", "diverged"]
    assert "nan" not in lines[3].split()[6]
    ds = build_dataset(make_record())
    ds["energy_error"].values[0] = np.linspace(0.0, -0.034, T)
    row = summary_table(ds).splitlines()[2].split()
    assert "E err [%]" in lines[0] and row[-3] == "3.4"
    assert summary_table(ds.drop_vars("energy_error")).splitlines()[2].split()[-3] == "-"


def test_summary_v_max_is_the_free_crack_s_largest_speed() -> None:
    """After a tip split the tracker may jump between branches (v of several c_s); after reaching the end a tip
    meets the strip's end: neither is a crack speed, so v_max stops at the first such sample."""
    ds = build_dataset(make_record())
    v = ds["v"].values
    v[0] = 0.5
    v[0, 7:] = 3.9
    status = ds["status"].values
    status[0, 7:] = 4  # tip_split
    table = summary_table(ds).splitlines()
    assert float(table[2].split()[7]) == 0.5 and float(table[2].split()[6]) == 3.9
    status[0, 7:] = 2  # reached_end
    assert float(summary_table(ds).splitlines()[2].split()[7]) == 0.5
    status[0, 7:] = 0
    assert float(summary_table(ds).splitlines()[2].split()[7]) == 3.9


def test_summary_v_max_leaves_out_the_start_s_release_transient() -> None:
    """A relaxed start's tip first moves at 1.5-2.4 c_s as the phase field settles, then the crack accelerates
    from about 0.7 c_s: v_max is the crack's, not the transient's; a crack from rest keeps all its samples."""
    ds = build_dataset(make_record())
    v = ds["v"].values
    n = v.shape[1]
    ramp = np.linspace(0.0, 0.6, n)
    v[0] = ramp
    v[0, :4] = [1.8, 1.5, 1.2, 0.9]
    assert release_samples(v[0]) >= 1
    assert float(summary_table(ds).splitlines()[2].split()[7]) == pytest.approx(0.6, abs=5e-5)
    v[0] = ramp
    assert release_samples(v[0]) == 0 and release_samples(np.full(n, np.nan)) == 0
    v[0, :2] = np.nan  # no speed before the second sample
    assert release_samples(v[0]) == 0


def test_summary_wander_column_is_the_path_s_largest_distance_from_its_line() -> None:
    ds = analyse_run(build_dataset(make_record()))
    lines = summary_table(ds).splitlines()
    col = [name for name, _ in COLUMNS].index("wander [xi]")
    assert "wander [xi]" in lines[0]
    assert float(lines[2].split()[col]) == pytest.approx(float(ds.path_wander[0]), rel=1e-2)
    assert summary_table(build_dataset(make_record())).splitlines()[2].split()[col] == "-"


def test_a_deformed_frame_folded_in_broken_material_plots_without_a_warning() -> None:
    """An open crack folds the deformed coordinates (X = x + u_x not monotonic) in its broken band, which the
    plot hides; matplotlib's warning about inferred cell edges is not shown to the user for it."""
    import warnings

    from matplotlib.figure import Figure

    from torchfrac.output.plot import deformed_pcolormesh

    x, y = np.meshgrid(np.arange(6.0), np.arange(4.0))
    X = x.copy()
    X[2, 3] = X[2, 1] - 0.5  # a fold on row 2
    energy = np.ma.masked_where(np.zeros_like(x, dtype=bool) | ((np.arange(4)[:, None] == 2) & (x > 0)), x * 0.1)
    ax = Figure().subplots()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = deformed_pcolormesh(ax, X, y, energy)
    assert not [w for w in caught if "pcolormesh" in str(w.message)]
    assert mesh.get_array().count() == energy.count()
