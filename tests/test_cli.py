"""The command line: a tiny run writes run.nc and the PNG; -m sweeps; bad input exits non-zero."""

import subprocess
import sys

import pytest
import xarray as xr

TINY = ["geometry.H=4.2", "geometry.W=8.4", "geometry.end_margin=1", "time.t_end=2", "output.interval=0.5"]


def _run(args, cwd):
    return subprocess.run([sys.executable, "-m", "torchfrac", *args], check=False, cwd=cwd, capture_output=True,
                          text=True,
                          timeout=300)


def test_tiny_run_writes_netcdf_png_and_summary(tmp_path):
    out = tmp_path / "run1"
    r = _run([*TINY, f"hydra.run.dir={out}"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (out / "run.nc").exists() and (out / "run.png").stat().st_size > 1000
    assert "v_final" in r.stdout and "status" in r.stdout
    ds = xr.open_dataset(out / "run.nc")
    assert ds.sizes["member"] == 1 and ds.sizes["time"] >= 4
    assert ds["tip_x"].attrs["units"] == "xi"


def test_batch_override_runs_members_in_one_file(tmp_path):
    out = tmp_path / "batch"
    r = _run([*TINY, "load.G0_over_Gamma0=[1.5,2.6]", f"hydra.run.dir={out}", "output.plot=false",
              "init.start=released"], cwd=tmp_path)  # the start is not what this test is about
    assert r.returncode == 0, r.stderr
    ds = xr.open_dataset(out / "run.nc")
    assert list(ds["G0_over_Gamma0"].values) == [1.5, 2.6]


@pytest.mark.heavy
def test_multirun_sweep_writes_one_run_per_value(tmp_path):
    sweep = tmp_path / "sweep"
    r = _run(["-m", *TINY, "load.G0_over_Gamma0=1.5,2.6", f"hydra.sweep.dir={sweep}", "output.plot=false",
              "init.start=released"],
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    files = sorted(sweep.glob("*/run.nc"))
    assert len(files) == 2
    loads = sorted(float(xr.open_dataset(f)["G0_over_Gamma0"].values[0]) for f in files)
    assert loads == [1.5, 2.6]


@pytest.mark.parametrize(
    "override, text",
    [("time.dt=0.5", "time.dt"), ("geometry.H=4.3", "geometry.H"), ("material.elasticity=rubber", "material.elasticity")],
)
def test_bad_input_exits_with_message(tmp_path, override, text):
    r = _run([*TINY, override, f"hydra.run.dir={tmp_path / 'bad'}"], cwd=tmp_path)
    assert r.returncode != 0
    assert text in r.stderr + r.stdout


def test_unknown_key_exits_non_zero(tmp_path):
    r = _run([*TINY, "material.youngs_modulus=3", f"hydra.run.dir={tmp_path / 'bad'}"], cwd=tmp_path)
    assert r.returncode != 0
    assert "youngs_modulus" in r.stderr + r.stdout
