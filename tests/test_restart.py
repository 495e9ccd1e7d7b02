"""Checkpoints, exact restarts, crash-safe streams, SIGTERM/kill -9, divergence freezing, failing sweep jobs."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import xarray as xr

from torchfrac.checkpoint import load_checkpoint
from torchfrac.config import ConfigError, to_config
from torchfrac.simulation import DIVERGED, STATE_FIELDS, Simulation

SMALL = {"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": 4.0},
         "output": {"interval": 0.5, "progress": False, "plot": False, "snapshot_times": [1.0, 3.0],
                    "checkpoint_interval": 1.0}}

CLI = ["geometry.H=8.19", "geometry.W=12.6", "geometry.end_margin=1", "time.t_end=5", "output.interval=0.25",
       "output.checkpoint_interval=1", "output.snapshot_times=[1,2,4.5]", "output.plot=false", "output.progress=false"]


def _cfg(path, **over):
    cfg = to_config(SMALL)
    cfg.output.path = str(path)
    for key, value in over.items():
        section, name = key.split("__") if "__" in key else (None, key)
        (cfg[section] if section else cfg)[name] = value
    return cfg


def _same_data(a: xr.Dataset, b: xr.Dataset) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.variables:
        assert a[name].equals(b[name]), name


def test_resume_keeps_snapshots_taken_off_their_scheduled_times(tmp_path):
    """dt = 0.0035 makes an output interval of 143 steps (0.5005 tau), so the snapshots scheduled at 1.0 and 1.5
    tau are taken at the samples 1.001 and 1.5015 tau: a resume from 2 tau keeps them (it lost them when it
    looked for the scheduled times themselves) and writes the snapshots of the uninterrupted run."""
    over = {"time__dt": 0.0035, "output__snapshot_times": [1.0, 1.5, 3.0]}
    Simulation.from_config(_cfg(tmp_path / "full/run.nc", **over)).run()
    Simulation.from_config(_cfg(tmp_path / "first/run.nc", time__t_end=2.0, **over)).run()
    Simulation.from_config(_cfg(tmp_path / "second/run.nc", resume=str(tmp_path / "first"), **over)).run()
    a = xr.open_dataset(tmp_path / "full/run.nc")
    b = xr.open_dataset(tmp_path / "second/run.nc")
    assert b.snapshot_time.values[:2] == pytest.approx([1.001, 1.5015])
    np.testing.assert_array_equal(a.snapshot_time.values, b.snapshot_time.values)
    np.testing.assert_array_equal(a.phi.values, b.phi.values)


def test_checkpoint_resume_is_bitwise_and_rewrites_the_same_series(tmp_path):
    full = Simulation.from_config(_cfg(tmp_path / "full/run.nc"))
    full.run()
    first = Simulation.from_config(_cfg(tmp_path / "first/run.nc", time__t_end=2.0))
    first.run()
    ck = torch.load(tmp_path / "first/checkpoint.pt", weights_only=True)
    assert ck["step"] == first.step and ck["t"] == pytest.approx(2.0) and "rng" in ck and ck["config_yaml"]
    second = Simulation.from_config(_cfg(tmp_path / "second/run.nc", resume=str(tmp_path / "first")))
    assert second.step == first.step
    second.run()
    assert second.step == full.step
    for name in STATE_FIELDS:
        assert torch.equal(getattr(full.state, name), getattr(second.state, name)), name
    a = xr.open_dataset(tmp_path / "full/run.nc")
    b = xr.open_dataset(tmp_path / "second/run.nc")
    _same_data(a, b)
    assert list(b.snapshot_time.values) == [1.0, 3.0, 4.0]
    assert b.attrs["run_status"] == "completed" and b.attrs["resumed_from"].endswith("checkpoint.pt")
    assert not list((tmp_path / "second").glob("*.partial.nc")), "streams are removed once run.nc is complete"


def test_treadmill_resume_is_bitwise_with_the_window_offsets(tmp_path):
    """A treadmill (members shifting by different amounts) stopped at t = 4 and resumed equals the run to t = 8:
    state, window offsets, treadmill and ramp energies, snapshots in the material frame."""
    def cfg(path, **over):
        c = _cfg(path, **over)
        c.geometry.kind = "treadmill"
        c.geometry.crack_tip = 0.5
        c.geometry.W = 16.8
        c.load.G0_over_Gamma0 = [2.0, 2.6]
        c.output.snapshot_times = [3.0, 6.0]
        return c

    full = Simulation.from_config(cfg(tmp_path / "full/run.nc", time__t_end=8.0))
    full.run()
    Simulation.from_config(cfg(tmp_path / "first/run.nc", time__t_end=4.0)).run()
    second = Simulation.from_config(cfg(tmp_path / "second/run.nc", time__t_end=8.0, resume=str(tmp_path / "first")))
    second.run()
    for name in STATE_FIELDS:
        assert torch.equal(getattr(full.state, name), getattr(second.state, name)), name
    assert (full.window_columns > 0).all() and full.window_columns[0] != full.window_columns[1]
    assert np.array_equal(full.window_columns, second.window_columns)
    _same_data(xr.open_dataset(tmp_path / "full/run.nc"), xr.open_dataset(tmp_path / "second/run.nc"))


def test_resume_refuses_a_different_config_and_names_the_keys(tmp_path):
    Simulation.from_config(_cfg(tmp_path / "a/run.nc", time__t_end=1.0)).run()
    bad = _cfg(tmp_path / "b/run.nc", resume=str(tmp_path / "a"))
    bad.material.beta = 0.3
    bad.load.G0_over_Gamma0 = 2.0
    with pytest.raises(ConfigError, match=r"material\.beta.*0\.28.*0\.3.*load\.G0_over_Gamma0|load\.G0_over_Gamma0.*"
                                          r"material\.beta"):
        Simulation.from_config(bad)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable torchfrac checkpoint"):
        Simulation.from_config(_cfg(tmp_path / "c/run.nc", resume=str(junk)))
    with pytest.raises(ConfigError, match="resume="):
        Simulation.from_config(_cfg(tmp_path / "c/run.nc", resume=str(tmp_path / "nowhere")))


def test_wall_clock_cadence_checkpoints_at_the_first_sample_after_the_interval(tmp_path, monkeypatch):
    """output.checkpoint_wall_interval: with the tau cadence off, a checkpoint at the first sample after each
    interval of wall time (the clock here advances 1 s per reading) and at the end; off, only at the end."""
    from torchfrac import simulation

    clock = iter(range(10**6))
    monkeypatch.setattr(simulation._time, "monotonic", lambda: float(next(clock)))
    over = {"time__t_end": 2.0, "output__checkpoint_interval": None}
    sim = Simulation.from_config(_cfg(tmp_path / "wall/run.nc", output__checkpoint_wall_interval=1.5, **over))
    sim.run()
    times = [c["t"] for c in sim.checkpoints]
    assert len(times) >= 3 and times[-1] == pytest.approx(2.0) and times == sorted(times)
    assert all(t == pytest.approx(round(t / 0.5) * 0.5) for t in times)  # at samples only
    off = Simulation.from_config(_cfg(tmp_path / "off/run.nc", output__checkpoint_wall_interval=None, **over))
    off.run()
    assert [c["t"] for c in off.checkpoints] == [pytest.approx(2.0)]


def test_kept_checkpoints_stay_beside_the_run_and_resume_bitwise(tmp_path):
    """output.checkpoint_keep_interval: a checkpoint every 1.5 tau is kept as checkpoint-tT.pt (a link to
    checkpoint.pt where that was written at the same sample, here at 3 tau; its own write at 1.5); a run
    resumed from the kept 1.5 tau one ends where the uninterrupted run does, bitwise."""
    full = Simulation.from_config(_cfg(tmp_path / "full/run.nc", output__checkpoint_keep_interval=1.5))
    full.run()
    kept = sorted(p.name for p in (tmp_path / "full").glob("checkpoint-t*.pt"))
    assert kept == ["checkpoint-t1.5.pt", "checkpoint-t3.pt"]
    for name, t in (("checkpoint-t1.5.pt", 1.5), ("checkpoint-t3.pt", 3.0)):
        ck = torch.load(tmp_path / "full" / name, weights_only=True)
        assert ck["t"] == pytest.approx(t)
    assert (tmp_path / "full/checkpoint.pt").stat().st_ino != (tmp_path / "full/checkpoint-t3.pt").stat().st_ino
    second = Simulation.from_config(_cfg(tmp_path / "second/run.nc",
                                         resume=str(tmp_path / "full/checkpoint-t1.5.pt")))
    assert second.t == pytest.approx(1.5)
    second.run()
    for name in STATE_FIELDS:
        assert torch.equal(getattr(full.state, name), getattr(second.state, name)), name
    off = Simulation.from_config(_cfg(tmp_path / "off/run.nc"))
    off.run()
    assert not list((tmp_path / "off").glob("checkpoint-t*.pt"))


def test_checkpoint_holds_plain_data_only(tmp_path):
    sim = Simulation.from_config(_cfg(tmp_path / "run.nc", time__t_end=0.5))
    path = sim.save_checkpoint(tmp_path / "ck.pt")
    ck = load_checkpoint(path)
    assert set(ck["state"]) == set(STATE_FIELDS)
    assert ck["format"] == "torchfrac-checkpoint" and isinstance(ck["torchfrac_version"], str)
    assert not list(tmp_path.glob(".*.tmp")), "no temporary file is left behind"


@pytest.mark.heavy
def test_one_unstable_member_is_frozen_and_the_others_equal_solo_runs():
    base = {"geometry": {"H": 8.19, "W": 12.6, "end_margin": 1.0}, "time": {"t_end": 1.5, "check_dt": False},
            "output": {"interval": 0.5, "progress": False}, "dtype": "float64",
            "init": {"start": "released"}}  # any deterministic start will do; this one needs no relaxation
    batch = Simulation.from_config({**base, "material": {"beta": [0.28, 40.0, 0.3]}})
    ds = batch.run()
    assert list(ds.final_status.values) == [0, DIVERGED, 0]
    assert ds.diverged_time.values[1] == pytest.approx(0.5)
    assert np.isfinite(ds.tip_x.values[1, 0]) and np.isnan(ds.tip_x.values[1, 1:]).all(), "last good sample kept"
    assert np.isnan(ds.phi.values[:, 1]).all() and np.isfinite(ds.phi.values[:, 0]).all()
    frozen = batch.state.u[1].clone()
    batch.advance(20)
    assert torch.equal(batch.state.u[1], frozen), "a frozen member does not move"
    for b, beta in ((0, 0.28), (2, 0.3)):
        solo = Simulation.from_config({**base, "material": {"beta": beta}})
        dsolo = solo.run()
        for name in ("tip_x", "total_energy", "dissipated_energy"):
            assert np.array_equal(ds[name].values[b], dsolo[name].values[0]), (b, name)


def _cli(args, **kw):
    return [sys.executable, "-m", "torchfrac", *args], kw


# The child CLI of the kill/SIGTERM test: torchfrac's own entry point, paused (by the test, not by a clock) once
# a checkpoint is written with at least N records streamed, until the parent has sent its signal and says go.
PAUSED_CLI = """
import sys, time
from pathlib import Path
import torchfrac.simulation as sim
ready, go, n = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
save = sim.Simulation.save_checkpoint
def paused_save(self, *args, **kw):
    out = save(self, *args, **kw)
    if len(self.recorder.series.time) >= n and not ready.exists():
        ready.touch()
        while not go.exists():
            time.sleep(0.01)
    return out
sim.Simulation.save_checkpoint = paused_save
sys.argv = ["torchfrac", *sys.argv[4:]]
from torchfrac.cli import main
main()
"""


def _wait_for(proc, flag: Path, timeout: float = 300.0) -> None:
    """Until the child touches ``flag`` (it then waits for the parent); fail if it exits first."""
    t0 = time.monotonic()
    while not flag.exists():
        assert proc.poll() is None, "the run ended before it reached its pause: " + proc.stderr.read()
        assert time.monotonic() - t0 < timeout, "the run did not reach its pause"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted CLI run of the kill/SIGTERM tests' config."""
    out = tmp_path_factory.mktemp("ref")
    r = subprocess.run([sys.executable, "-m", "torchfrac", *CLI, f"hydra.run.dir={out}"], capture_output=True,
                       text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    return xr.open_dataset(out / "run.nc")


@pytest.mark.heavy
@pytest.mark.xdist_group("restart_reference")  # one worker runs the reference fixture for both
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_run_leaves_readable_output_and_resumes_to_the_same_file(tmp_path, reference, sig):
    run1 = tmp_path / "run1"
    ready, go = tmp_path / "paused", tmp_path / "go"
    proc = subprocess.Popen([sys.executable, "-c", PAUSED_CLI, str(ready), str(go), "10", *CLI, f"hydra.run.dir={run1}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(proc, ready)
        with xr.open_dataset(run1 / "run.partial.nc") as part:
            assert part.sizes["time"] >= 10 and (run1 / "checkpoint.pt").exists()
        proc.send_signal(sig)
        go.touch()
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        with xr.open_dataset(run1 / "run.partial.nc") as part:
            n = part.sizes["time"]
            assert n >= 10 and part.tip_x.attrs["units_scale"] == "xi"
            assert np.array_equal(part.tip_x.values.T, reference.tip_x.values[:, :n]), "streamed records are exact"
        assert not (run1 / "run.nc").exists()
    else:
        assert proc.returncode == 143, err
        with xr.open_dataset(run1 / "run.nc") as ds:
            assert ds.attrs["run_status"] == "interrupted by SIGTERM"
            t_stop = float(ds.time.values[-1])
        assert load_checkpoint(run1)["t"] == pytest.approx(t_stop)
        assert json.loads((run1 / "status.json").read_text())["run_status"] == "interrupted by SIGTERM"
        assert not list(run1.glob("*.partial.nc"))
    run2 = tmp_path / "run2"
    ck_step = int(load_checkpoint(run1)["step"])
    r = subprocess.run([sys.executable, "-m", "torchfrac", *CLI, f"hydra.run.dir={run2}", f"resume={run1}"],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(run2 / "run.nc") as resumed:
        _same_data(reference, resumed)
    # the throughput counts the steps of this process only, not the checkpoint's
    done = re.search(r"(\d+) steps \((\d+) in this process\)", (run2 / "cli.log").read_text())
    assert done and int(done[1]) == 1000 and 0 < ck_step < 1000 and int(done[2]) == 1000 - ck_step, done


@pytest.mark.heavy
def test_a_failing_job_does_not_stop_the_sweep_and_says_why(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", "geometry.H=8.19", "geometry.W=12.6", "geometry.end_margin=1", "time.t_end=1", "output.interval=0.5",
            "time.check_dt=false", "output.plot=false", "init.start=released", "material.beta=0.28,40,-1",
            f"hydra.sweep.dir={sweep}"]
    r = subprocess.run([sys.executable, "-m", "torchfrac", *args], capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr
    status = {int(p.parent.name): json.loads(p.read_text()) for p in sweep.glob("*/status.json")}
    assert sorted(status) == [0, 1, 2]
    assert status[0]["run_status"] == "completed" and status[0]["exit_code"] == 0
    assert status[1]["run_status"] == "diverged" and status[1]["member_status"] == ["diverged"]
    with xr.open_dataset(sweep / "1" / "run.nc") as ds:
        assert int(ds.final_status.values[0]) == DIVERGED
    assert status[2]["run_status"] == "invalid config" and "material.beta" in status[2]["error"]
    assert not (sweep / "2" / "run.nc").exists()


def test_output_size_is_estimated_and_capped(tmp_path):
    cfg = _cfg(tmp_path / "run.nc", time__t_end=1.0, init__start="released")  # sizes only: no relaxation needed
    sim = Simulation.from_config(cfg)
    sz = sim.sizes
    nodes = sim.grid.nx * sim.grid.ny
    assert sz["snapshot_bytes"] == 4 * nodes * 4
    assert sz["output_bytes"] > sz["file_bytes"] >= 2 * sz["snapshot_bytes"]
    cfg.output.snapshot_times = [0.1 * i for i in range(10)]
    cfg.output.max_bytes = 1.0e5
    with pytest.raises(ConfigError, match=r"output\.max_bytes.*per snapshot"):
        Simulation.from_config(cfg)
    cfg.output.max_bytes = None
    Simulation.from_config(cfg)
    assert not (tmp_path / "run.nc").exists()


def test_sigint_in_process_stops_with_checkpoint_and_complete_file(tmp_path):
    cfg = _cfg(tmp_path / "run.nc", time__t_end=500.0, load__G0_over_Gamma0=0.8)  # arrests: runs until stopped
    sim = Simulation.from_config(cfg)
    sample = sim._sample
    sent = []

    def sample_then_interrupt():  # the user's Ctrl-C, sent at the third sample (an event, not a clock)
        sample()
        if len(sim.recorder.series.time) == 3:
            sent.append(sim.t)
            os.kill(os.getpid(), signal.SIGINT)

    sim._sample = sample_then_interrupt
    before = signal.getsignal(signal.SIGINT)  # Python's default_int_handler, or SIG_IGN under nohup / a background job
    sim.run()
    assert sim.run_status == "interrupted by SIGINT" and sent == [pytest.approx(1.0)]
    assert sim.t == pytest.approx(1.0), "it stops at the end of the output interval the signal came in"
    assert signal.getsignal(signal.SIGINT) is before, "the handler is restored"
    with xr.open_dataset(tmp_path / "run.nc") as ds:
        assert ds.attrs["run_status"] == "interrupted by SIGINT"
        assert float(ds.time.values[-1]) == pytest.approx(sim.t)
    assert load_checkpoint(tmp_path)["step"] == sim.step


def test_resume_with_another_dt_keeps_counting_time_from_the_checkpoint(tmp_path):
    Simulation.from_config(_cfg(tmp_path / "a/run.nc", time__t_end=1.0, output__snapshot_times=[])).run()
    sim = Simulation.from_config(_cfg(tmp_path / "b/run.nc", time__t_end=2.0, time__dt=0.0025,
                                      output__snapshot_times=[], resume=str(tmp_path / "a")))
    ds = sim.run()
    assert sim.t == pytest.approx(2.0) and sim.step == 200 + 400
    assert np.allclose(np.diff(ds.time.values), 0.5)


def test_resume_may_switch_the_regularisations_off(tmp_path):
    """A numerics check from a checkpoint: time.phi_keep and material.void_quench may change on resume, and the
    resumed run steps without them."""
    Simulation.from_config(_cfg(tmp_path / "a/run.nc", time__t_end=1.0, output__snapshot_times=[])).run()
    cfg = _cfg(tmp_path / "b/run.nc", time__t_end=1.5, time__phi_keep=0.0, output__snapshot_times=[],
               resume=str(tmp_path / "a"))
    cfg.material.void_quench = False
    sim = Simulation.from_config(cfg)
    assert not sim.model.void_quench and sim.model.phi_keep == 0.0
    ds = sim.run()
    assert sim.t == pytest.approx(1.5) and ds.attrs["void_quench"] == 0


def _checkpoint_without(tmp_path, key: str):
    """The 1 tau checkpoint of a run, its config's ``key`` line (two-space indented) taken out: a checkpoint
    written before that key existed."""
    Simulation.from_config(_cfg(tmp_path / "a/run.nc", time__t_end=1.0, output__snapshot_times=[])).run()
    ck_path = tmp_path / "a/checkpoint.pt"
    ck = torch.load(ck_path, weights_only=True)
    ck["config_yaml"] = re.sub(rf"\n  {key}: [^\n]*", "", ck["config_yaml"])
    assert key not in ck["config_yaml"]
    torch.save(ck, ck_path)
    return ck_path


def test_resume_accepts_changed_and_missing_diagnostics_keys(tmp_path):
    """diagnostics.* only measure and flag: a checkpoint from before a diagnostics key existed still resumes."""
    ck_path = _checkpoint_without(tmp_path, "energy_warn")
    sim = Simulation.from_config(_cfg(tmp_path / "b/run.nc", time__t_end=1.5, output__snapshot_times=[],
                                      diagnostics__energy_diverged=0.25, resume=str(ck_path)))
    sim.run()
    assert sim.t == pytest.approx(1.5)


def test_resume_accepts_a_checkpoint_from_before_init_seed_max_cycles(tmp_path):
    """init.seed_max_cycles only caps a stage of the start's relaxation, which a resume does not redo: the
    campaign's checkpoints, written before the key existed, still resume (and with another value of it)."""
    ck_path = _checkpoint_without(tmp_path, "seed_max_cycles")
    cfg = _cfg(tmp_path / "b/run.nc", time__t_end=1.5, output__snapshot_times=[], resume=str(ck_path))
    cfg.init.seed_max_cycles = 7
    sim = Simulation.from_config(cfg)
    sim.run()
    assert sim.t == pytest.approx(1.5)
