"""A parallel sweep on this machine (Hydra's joblib launcher, conf/hydra/launcher/local.yaml) merged by
`torchfrac collect`; the thread share of each job (torchfrac.jobs)."""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from helpers import require_or_skip

from torchfrac.config import resolve
from torchfrac.errors import ConfigError
from torchfrac.jobs import available_cpus, concurrent_jobs, job_device_index, job_threads
from torchfrac.tools import collect as collect_tool

JOBLIB = {"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"}
SLURM = {"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"}
TINY = ["geometry.H=4.41", "geometry.W=8.4", "geometry.end_margin=1", "output.interval=0.5", "init.start=released",
        "output.plot=false", "output.progress=false"]


def test_each_job_takes_its_share_of_the_cpus():
    assert job_threads(None, None, 16) is None  # a run alone: torch's default
    assert job_threads(None, {**JOBLIB, "n_jobs": 4}, 16) == 4
    assert job_threads(None, {**JOBLIB, "n_jobs": 3}, 2) == 1
    assert job_threads(None, {**JOBLIB, "n_jobs": -1}, 16) == 1  # joblib: -1 is one job per CPU
    assert concurrent_jobs(-2, 16) == 15
    assert job_threads(None, {**SLURM, "cpus_per_task": 8}, 64) == 8
    assert job_threads(3, {**JOBLIB, "n_jobs": 4}, 16) == 3  # solver.threads wins
    assert [job_device_index(k, 2) for k in range(4)] == [0, 1, 0, 1]
    assert job_device_index(3, 1) is None


def test_joblib_sweep_of_two_jobs_runs_in_parallel_and_collect_merges_them(tmp_path):
    require_or_skip(importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is not None,
                    "hydra-joblib-launcher (test extra)")
    sweep = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "torchfrac", "-m", "hydra/launcher=local", "hydra.launcher.n_jobs=2",
                        *TINY, "load.G0_over_Gamma0=[1.5,2.6]", "time.t_end=1,1.5", f"hydra.sweep.dir={sweep}"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert "Joblib.Parallel(n_jobs=2" in r.stdout + r.stderr
    share = max(1, available_cpus() // 2)
    for job in ("0", "1"):
        assert f"job {job}: torch threads {share}" in (sweep / job / "cli.log").read_text()

    collect = collect_tool
    out = tmp_path / "merged.nc"
    assert collect.main([str(sweep), "-o", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds.sizes["member"] == 4 and list(ds.member.values) == [0, 1, 2, 3]
    assert list(ds.G0_over_Gamma0.values) == [1.5, 2.6, 1.5, 2.6]
    assert list(ds.time_t_end.values) == [1.0, 1.0, 1.5, 1.5] and ds.time_t_end.attrs["units_scale"] == "tau"
    assert ds.attrs["swept_keys"] == "time.t_end" and list(ds.run_member.values) == [0, 1, 0, 1]
    assert [str(f).split("/")[-2] for f in ds.run_file.values] == ["0", "0", "1", "1"]
    # the shorter jobs end at t = 1: NaN afterwards, their status carried on
    assert list(ds.time.values) == [0.0, 0.5, 1.0, 1.5]
    assert np.isnan(ds.tip_x.values[:2, -1]).all() and np.isfinite(ds.tip_x.values[2:]).all()
    assert ds.status.dtype == np.int8 and (ds.status.values[:2, -1] == ds.status.values[:2, -2]).all()
    for name in ("tip_x", "v", "strain_energy", "G0_over_Gamma0"):
        assert {"units", "long_name"} <= set(ds[name].attrs)
    assert ds.attrs["Conventions"] == "CF-1.10" and "merged along member" in ds.attrs["history"].splitlines()[-1]
    for job in ("0", "1"):
        one = xr.open_dataset(sweep / job / "run.nc")
        sel = ds.where(ds.run_file.str.endswith(f"/{job}/run.nc"), drop=True).isel(time=slice(0, one.sizes["time"]))
        np.testing.assert_array_equal(sel.tip_x.values, one.tip_x.values)


def test_bad_thread_count_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"solver\.threads"):
        resolve({"solver": {"threads": 0}})


def test_a_relative_output_path_of_a_sweep_job_goes_into_its_own_directory(tmp_path):
    sweep = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "torchfrac", "-m", *TINY, "time.t_end=0.5", "output.path=res.nc",
                        "load.G0_over_Gamma0=1.5,2.6", f"hydra.sweep.dir={sweep}"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert (sweep / "0" / "res.nc").is_file() and (sweep / "1" / "res.nc").is_file()
    assert not (tmp_path / "res.nc").exists()
