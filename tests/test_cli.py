"""The command line: a tiny run writes run.nc, the PNG and status.json (wall time, steal); -m sweeps; bad input exits non-zero."""

import json
import subprocess
import sys
from pathlib import Path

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
    assert ds["tip_x"].attrs["units_scale"] == "xi" and ds["tip_x"].attrs["units"] == "1"
    status = json.loads((out / "status.json").read_text())
    assert status["wall_s"] > 0 and "steps" in (out / "cli.log").read_text()
    if Path("/proc/stat").exists():  # Linux: the hypervisor's share of the CPU time, in the log too
        assert 0.0 <= status["cpu_steal"] <= 1.0 and "hypervisor steal" in (out / "cli.log").read_text()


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


def test_steal_meter_reads_the_hypervisors_share_of_cpu_time(tmp_path):
    from torchfrac.progress import StealMeter, cpu_jiffies

    stat = tmp_path / "stat"
    stat.write_text("cpu  100 0 50 800 10 0 5 35 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n")
    assert cpu_jiffies(stat) == (35, 1000)
    meter = StealMeter(stat)
    stat.write_text("cpu  160 0 70 820 10 0 5 135 0 0\n")  # 200 ticks more, 100 of them stolen
    assert meter.fraction() == 0.5
    assert StealMeter(tmp_path / "missing").fraction() is None
    stat.write_text("intr 1 2 3\n")
    assert cpu_jiffies(stat) is None


def test_cpu_model_reads_cpuinfo_and_falls_back_to_platform(tmp_path):
    import platform

    from torchfrac.progress import cpu_model

    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Test CPU @ 2.60GHz\nflags\t\t: fpu\n")
    assert cpu_model(info) == "Test CPU @ 2.60GHz"
    assert cpu_model(tmp_path / "missing") == (platform.processor() or platform.machine())
    # a VM's generic name with the family, the model and the widest vector unit, from the first processor
    block = "processor\t: {}\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\nflags\t\t: fpu {}\n\n"
    info.write_text(block.format(0, "fma avx2 sha_ni") + block.format(1, "avx2 avx512f"))
    assert cpu_model(info) == "AMD EPYC (family 25 model 1, AVX2)"
    info.write_text(block.format(0, "avx2 avx512f avx512bw"))
    assert cpu_model(info) == "AMD EPYC (family 25 model 1, AVX-512)"
