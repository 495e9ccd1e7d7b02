"""torchfrac.output.collect: runs on other grids are refused naming the key; no torch or Hydra needed."""

import subprocess
import sys

import pytest
import xarray as xr
from helpers import load_script

import torchfrac
from torchfrac.output.collect import MergeError, collect, find_runs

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
    assert load_script("collect").main([str(run_file), str(other.parent), "-o", str(tmp_path / "m.nc")]) == 2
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
