"""torchfrac.output.collect: runs on other grids are refused naming the key; no torch or Hydra needed."""

import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

import torchfrac
from torchfrac.output.collect import MergeError, collect, find_runs, open_run
from torchfrac.tools import collect as collect_tool
from torchfrac.units import UNITS_NOTE, base_long_name, var_attrs

TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 0.5},
        "init": {"start": "released"}, "output": {"interval": 0.5, "progress": False, "plot": False}}


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.nc"
    torchfrac.simulate(TINY, path=path)
    return path


def _variant(run_file, tmp_path, attr, value):
    """A copy of the run whose global attribute ``attr`` says ``value`` (another grid or dt)."""
    ds = xr.open_dataset(run_file).load()
    ds.attrs[attr] = value
    out = tmp_path / attr / "run.nc"
    out.parent.mkdir()
    ds.to_netcdf(out)
    return out


@pytest.mark.parametrize("attr, value, key", [("dt", 0.004, "time.dt"), ("dx", 0.2, "grid.dx"),
                                              ("W", 10.5, "geometry.W"), ("nx", 51, "nx"),
                                              ("geometry", "treadmill", "geometry.kind")])
def test_runs_on_another_grid_or_dt_are_refused_naming_the_key(run_file, tmp_path, capsys, attr, value, key):
    other = _variant(run_file, tmp_path, attr, value)
    with pytest.raises(MergeError, match=rf"differ in {key}"):
        collect([run_file, other], tmp_path / "m.nc")
    assert collect_tool.main([str(run_file), str(other.parent), "-o", str(tmp_path / "m.nc")]) == 2
    assert f"differ in {key}" in capsys.readouterr().err and not (tmp_path / "m.nc").exists()


def test_runs_on_one_grid_merge_with_their_parameters(run_file, tmp_path):
    ds = collect([run_file, run_file.parent], tmp_path / "m.nc")
    assert ds.sizes["member"] == 2 and ds.attrs["swept_keys"] == ""
    assert xr.open_dataset(tmp_path / "m.nc").tip_x.attrs["units_scale"] == "xi"
    with pytest.raises(MergeError, match="no such file"):
        find_runs([tmp_path / "missing"])


def test_collect_imports_no_torch_and_no_hydra():
    code = ("import sys, torchfrac.output.collect\n"
            "bad = [m for m in sys.modules if m in ('torch', 'hydra') or m.startswith('torchfrac.simulation')]\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr


ARCHIVED = Path(__file__).resolve().parent.parent / "docs" / "reproduction" / "runs" / "figS4_small" / "base" / "job0"


def _as_written_before(ds: xr.Dataset) -> xr.Dataset:
    """ds with its attributes as torchfrac wrote them before torchfrac.units: the scale in units."""
    ds = ds.copy()
    for var in ds.variables.values():
        if "units_scale" in var.attrs:
            var.attrs = {**var.attrs, "units": var.attrs["units_scale"], "long_name": base_long_name(var.attrs)}
            del var.attrs["units_scale"]
    return ds


def test_a_file_written_before_the_units_convention_reads_in_it(run_file, tmp_path):
    """An archived series (units "xi", "tau", ... as written before torchfrac.units) comes back with units "1" and
    the scale in units_scale, lazily too; merged with a run written now, the sweep has one convention."""
    with xr.open_dataset(ARCHIVED / "series.nc") as raw:
        assert raw.tip_x.attrs["units"] == "xi" and "units_scale" not in raw.tip_x.attrs, "the archive as written"
    old = open_run(ARCHIVED / "series.nc")
    assert old.tip_x.attrs == var_attrs("xi", "crack tip x position (phi = 1/2 contour)")
    assert old.time.attrs["units_scale"] == "tau" and old.G.attrs["units_scale"] == "Gamma_0"
    assert old.attrs["units_note"] == UNITS_NOTE and "units_scale" not in old.eps_yy.attrs
    assert {v.attrs.get("units", "1") for v in old.variables.values()} == {"1"}
    with open_run(ARCHIVED / "series.nc", load=False) as lazy:
        assert lazy.v.attrs["units"] == "1" and lazy.v.attrs["units_scale"] == "c_s"
    new = open_run(run_file)
    before = tmp_path / "before" / "run.nc"
    before.parent.mkdir()
    _as_written_before(new).to_netcdf(before)
    with xr.open_dataset(before) as raw:
        assert raw.tip_x.attrs["units"] == "xi" and raw.strain_energy.attrs["units"] == "mu"
    merged = collect([before, run_file], tmp_path / "m.nc")
    with xr.open_dataset(tmp_path / "m.nc") as back:
        assert set(back.variables) == set(merged.variables)
        for name, var in back.variables.items():
            assert var.attrs.get("units", "1") == "1", name
            if name in new.variables:
                assert var.attrs.get("units_scale") == new[name].attrs.get("units_scale"), name
        assert back.x.attrs == new.x.attrs and back.strain_energy.attrs["units_scale"] == "mu"
