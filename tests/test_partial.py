"""A run's partial stream (run.partial.nc) reads like its finished run.nc: derived series, status, split record,
analysis; the file finders fall back to it; reading it needs no torch."""

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import torchfrac
from torchfrac.output.collect import find_runs, load_runs, open_run
from torchfrac.output.netcdf import SERIES_ATTRS, SNAPSHOT_ATTRS
from torchfrac.output.stream import RunStreams, read_partial
from torchfrac.tools import phase_diagram as phase_diagram_tool
from torchfrac.tools import replot as replot_tool

SMALL = {"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": 3.0},
         "output": {"interval": 0.25, "progress": False, "plot": False, "snapshot_times": [1.0]}}


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    """A finished run whose streams were kept (not removed once run.nc was written): (run.nc, run.partial.nc)."""
    out = tmp_path_factory.mktemp("kept") / "run.nc"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RunStreams, "remove", RunStreams.close)
        torchfrac.simulate(SMALL, path=out)
    return out, out.with_name("run.partial.nc")


def _equal(a: xr.DataArray, b: xr.DataArray, name: str) -> None:
    assert a.dims == b.dims, name
    np.testing.assert_array_equal(a.values, b.values, err_msg=name)


def test_partial_stream_reads_as_the_finished_run(kept):
    final_path, partial_path = kept
    final = xr.open_dataset(final_path).load()
    part = read_partial(partial_path)
    assert set(final.data_vars) - set(SNAPSHOT_ATTRS) == set(part.data_vars), "every variable but the snapshots"
    for name in part.data_vars:
        _equal(part[name], final[name], name)
        for key in ("units", "units_scale", "long_name"):
            assert part[name].attrs.get(key) == final[name].attrs.get(key), (name, key)
    for name in ("G0_over_Gamma0", "beta", "seed", "eps_yy", "time"):
        _equal(part[name], final[name], name)
    for key in ("H", "dx", "dt", "geometry", "nx", "config", "Conventions", "source"):
        assert part.attrs[key] == final.attrs[key], key
    assert part.attrs["run_status"].startswith(f"partial: {final.sizes['time']} samples to t = 3 tau")
    assert "read_partial" in part.attrs["history"]
    assert part.attrs["regime_split_samples"] == final.attrs["regime_split_samples"]


def test_open_run_and_the_finders_fall_back_to_the_partial_stream(kept, tmp_path):
    final_path, partial_path = kept
    job = tmp_path / "sweep" / "0"
    job.mkdir(parents=True)
    (job / "run.partial.nc").write_bytes(partial_path.read_bytes())
    done = tmp_path / "sweep" / "1"
    done.mkdir()
    (done / "run.nc").write_bytes(final_path.read_bytes())
    (done / "run.partial.nc").write_bytes(partial_path.read_bytes())
    assert find_runs([tmp_path / "sweep"]) == [job / "run.partial.nc", done / "run.nc"]
    assert find_runs([job]) == [job / "run.partial.nc"]
    merged = load_runs([tmp_path / "sweep"])
    assert merged.sizes["member"] == 2 and "phi" not in merged and str(job) in merged.attrs["snapshots_note"]
    np.testing.assert_array_equal(merged.v.values[0], merged.v.values[1])
    assert open_run(job / "run.partial.nc").attrs["run_status"].startswith("partial")
    with open_run(final_path, load=False) as lazy:
        assert lazy.attrs["run_status"] == "completed"
    with pytest.raises(ValueError, match="not a series stream"):
        read_partial(final_path)
    with pytest.raises(ValueError, match="not a series stream"):
        read_partial(final_path.with_name("run.snapshots.partial.nc"))


def test_phase_diagram_script_maps_a_run_in_progress(kept, tmp_path, capsys):
    _, partial_path = kept
    job = tmp_path / "job"
    job.mkdir()
    (job / "run.partial.nc").write_bytes(partial_path.read_bytes())
    assert phase_diagram_tool.main([str(job), "-o", str(tmp_path / "map.png")]) == 0
    assert (tmp_path / "map.png").is_file() and "1 run(s)" in capsys.readouterr().out


def test_replot_draws_a_run_in_progress(kept, tmp_path, capsys):
    _, partial_path = kept
    job = tmp_path / "job"
    job.mkdir()
    (job / "run.partial.nc").write_bytes(partial_path.read_bytes())
    assert replot_tool.main([str(job)]) == 0
    out = capsys.readouterr().out
    assert (job / "run.partial.png").is_file() and "partial: 13 samples to t = 3 tau" in out and "regime" in out


def test_scripts_refuse_a_stream_of_an_older_version_with_the_reason(kept, tmp_path, capsys):
    _, partial_path = kept
    job = tmp_path / "old"
    job.mkdir()
    with xr.open_dataset(partial_path) as ds:  # a stream as written before the member record was streamed
        ds.load().drop_vars(["diverged_time", "split_time", "split_d", "split_y", "split_side"]).to_netcdf(
            job / "run.partial.nc")
    assert replot_tool.main([str(job)]) == 2
    assert "lacks diverged_time" in capsys.readouterr().err
    assert phase_diagram_tool.main([str(job), "-o", str(tmp_path / "m.png")]) == 2
    assert "not a series stream" in capsys.readouterr().err and not (tmp_path / "m.png").exists()


def _synthetic_stream(path, n_time: int, split_at: int | None) -> None:
    """A stream of 1 member running straight at 1 xi/tau (beta 1) whose split is recorded at sample split_at."""
    members = {"G0_over_Gamma0": np.array([2.0]), "ell0_over_xi": np.array([0.29]), "ec_over_mu": np.array([0.1]),
               "beta": np.array([1.0]), "seed": np.array([0]), "eps_yy": np.array([0.05])}
    derived = ("vx", "vy", "v", "G", "G_steady", "energy_error", "left_v", "crack_length", "left_tip_x", "left_tip_y")
    names = tuple(k for k in SERIES_ATTRS if k not in derived)
    cfg = "diagnostics:\n  split_samples: 2\n"
    streams = RunStreams(path, members, np.arange(3.0), np.arange(2.0), cfg, SERIES_ATTRS, names, {"H": 10.0})
    for i in range(n_time):
        t = 0.5 * i
        split = split_at is not None and i >= split_at + 1  # confirmed one sample after the streak began
        values = {k: np.array([0.0]) for k in names}
        values.update(tip_x=np.array([t]), d=np.array([t]), total_energy=np.array([10.0]),
                      branches=np.array([2.0 if split_at is not None and i >= split_at else 1.0]))
        state = {"diverged_time": np.array([np.nan]), "split_time": np.array([0.5 * split_at if split else np.nan]),
                 "split_d": np.array([0.5 * split_at if split else np.nan]),
                 "split_y": np.array([0.1 if split else np.nan]), "split_side": np.array([1 if split else 0])}
        streams.sample(t, values, np.array([4 if split else 0], dtype=np.int8), state)
    streams.close()


def test_a_split_recorded_in_the_stream_is_read_and_judged(tmp_path):
    path = tmp_path / "run.nc"
    _synthetic_stream(path, 40, split_at=30)
    ds = read_partial(path.with_name("run.partial.nc"))
    assert float(ds.split_time[0]) == 15.0 and float(ds.split_d[0]) == 15.0 and int(ds.split_side[0]) == 1
    assert float(ds.split_v[0]) == pytest.approx(1.0)
    assert float(ds.v[0, 10]) == pytest.approx(1.0) and float(ds.energy_error[0, -1]) == 0.0
    assert ds.regime.attrs["flag_meanings"].split()[int(ds.regime[0])] == "tip_split"
    assert int(ds.final_status[0]) == 4 and np.isnan(float(ds.diverged_time[0])) and ds.attrs["H"] == 10.0


def test_an_empty_stream_is_refused(tmp_path):
    _synthetic_stream(tmp_path / "run.nc", 0, split_at=None)
    with pytest.raises(ValueError, match="no sample yet"):
        read_partial(tmp_path / "run.partial.nc")


def test_reading_a_partial_stream_imports_no_torch(kept):
    code = ("import sys\nfrom torchfrac.output.collect import open_run\n"
            f"ds = open_run({str(kept[1])!r})\nassert 'v' in ds and 'regime' in ds\n"
            "assert 'torch' not in sys.modules and not any(m.startswith('torchfrac.simulation') for m in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr

