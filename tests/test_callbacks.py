"""The run loop's callbacks (torchfrac.callbacks): schedules fire when they should, each part's state_dict round
trip, the checkpoint assembled from them, and a checkpoint written before the callbacks existed resumes."""

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from torchfrac.callbacks import (
    AnyOf,
    BlockInterval,
    EverySample,
    LoadRamp,
    SampleInterval,
    Sampler,
    Snapshots,
    SpecifiedTimes,
    TimeInterval,
    TreadmillWindow,
    WallTimeInterval,
    Watchdog,
    freeze,
    merge_states,
)
from torchfrac.callbacks.sampler import sampled_names
from torchfrac.checkpoint import load_checkpoint
from torchfrac.config import to_config
from torchfrac.recording import DIVERGED, Recorder
from torchfrac.simulation import STATE_FIELDS, Simulation
from torchfrac.state import State

DATA = Path(__file__).resolve().parent / "data"


class Clock:
    def __init__(self, t=0.0):
        self.t = t


def _fires(schedule, times, sim=None):
    """Sample times at which ``schedule`` is due (each firing reported back to it)."""
    sim = sim or Clock(times[0])
    schedule.initialize(sim)
    out = []
    for t in times[1:]:
        sim.t = t
        if schedule.due(sim):
            out.append(t)
            schedule.fired(sim)
    return out


def test_time_interval_fires_at_the_first_sample_at_or_after_each_multiple():
    samples = [round(0.3 * i, 10) for i in range(12)]  # 0, 0.3, ..., 3.3
    assert _fires(TimeInterval(1.0), samples) == [1.2, 2.1, 3.0]
    assert _fires(TimeInterval(1.0), [1.0, 1.5, 2.0, 2.5]) == [2.0], "re-armed from the start time, not before"
    with pytest.raises(ValueError):
        TimeInterval(0)


def test_specified_times_fire_once_per_sample_and_skip_the_past():
    s = SpecifiedTimes([3.0, 1.0, 1.1, 0.0])
    assert _fires(s, [0.0, 0.5, 1.2, 2.0, 3.0, 4.0]) == [1.2, 3.0]  # 1.0 and 1.1 served by one sample
    assert _fires(s, [1.5, 2.0, 3.0]) == [3.0], "a resumed run does not retake what lies before it"


def test_wall_time_interval_counts_from_the_last_firing(monkeypatch):
    import time

    now = [100.0]
    monkeypatch.setattr(time, "monotonic", lambda: now[0])
    s = WallTimeInterval(10.0)
    s.initialize(Clock())
    now[0] = 109.0
    assert not s.due(Clock())
    now[0] = 110.0
    assert s.due(Clock())
    now[0] = 112.0
    s.fired(Clock())
    now[0] = 121.0
    assert not s.due(Clock())


def test_wall_time_interval_counts_the_work_before_the_run_not_yet_saved(monkeypatch):
    """A start whose static relaxation took 9 minutes (the simulation built at t = 0 s, run from 540 s): the
    10-minute cadence is due one minute into the run, not ten, so a stop then loses at most its cadence."""
    import time

    now = [540.0]
    monkeypatch.setattr(time, "monotonic", lambda: now[0])
    sim = Clock()
    sim.unsaved_since = 0.0
    s = WallTimeInterval(600.0)
    s.initialize(sim)
    now[0] = 599.0
    assert not s.due(sim)
    now[0] = 600.0
    assert s.due(sim)
    sim.unsaved_since = 700.0  # a later run of the same simulation, after a checkpoint
    now[0] = 750.0
    s.initialize(sim)
    assert not s.due(sim) and s.next == 1300.0


def test_any_of_restarts_every_part_when_one_fires(monkeypatch):
    import time

    now = [0.0]
    monkeypatch.setattr(time, "monotonic", lambda: now[0])
    s = AnyOf(TimeInterval(1.0), WallTimeInterval(5.0))
    sim = Clock(0.0)
    s.initialize(sim)
    sim.t, now[0] = 0.5, 6.0
    assert s.due(sim)  # the wall clock's
    s.fired(sim)
    sim.t, now[0] = 1.0, 7.0
    assert s.due(sim)  # the tau interval's
    s.fired(sim)
    sim.t, now[0] = 1.5, 11.0
    assert not s.due(sim), "the tau firing restarted the wall interval too"
    assert not AnyOf().due(sim)
    assert BlockInterval(0.1).steps(0.005) == 20 and BlockInterval(0.1).steps(0.3) == 1


def test_state_dicts_round_trip_and_merge_into_one_checkpoint():
    ramp = LoadRamp(np.array([0.2, 0.3]), 5.0)
    ramp.start_at(np.array([0.1, 0.1]))
    ramp.eps_applied, ramp.ramp_work = np.array([0.15, 0.2]), np.array([1.0, 2.0])
    window = TreadmillWindow(2)
    window.columns, window.energy = np.array([3, 7]), np.array([-0.5, 0.25])
    ck = merge_states([{"t": 1.0, "host": {"status": torch.zeros(2)}}, ramp.state_dict(), window.state_dict()])
    assert set(ck["host"]) == {"status", "eps_start", "eps_applied", "ramp_work", "window_columns",
                               "treadmill_energy"}
    ramp2, window2 = LoadRamp(np.array([0.2, 0.3]), 5.0), TreadmillWindow(2)
    ramp2.load_state_dict(ck)
    window2.load_state_dict(ck)
    for k in LoadRamp.KEYS:
        assert np.array_equal(getattr(ramp2, k), getattr(ramp, k)), k
    assert np.array_equal(window2.columns, window.columns) and window2.columns.dtype == np.int64
    assert np.array_equal(window2.energy, window.energy)
    assert ramp2.strain(5.0).tolist() == [0.2, 0.3] and ramp2.strain(0.0).tolist() == [0.1, 0.1]
    with pytest.raises(ValueError, match="claimed twice"):
        merge_states([ramp.state_dict(), ramp.state_dict()])
    with pytest.raises(ValueError, match="claimed twice"):
        merge_states([{"t": 1.0}, {"t": 2.0}])


def _v3_config(path, **over):
    spec = importlib.util.spec_from_file_location("make_v3_checkpoint", DATA / "make_v3_checkpoint.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cfg = to_config(mod.CFG)
    cfg.output.path = str(path)
    for k, v in over.items():
        cfg[k] = v
    return cfg, mod.SERIES


def test_a_checkpoint_written_before_the_callbacks_resumes(tmp_path):
    """tests/data/checkpoint_v3_treadmill.pt was written by the code of d3cdfea (Simulation listing the checkpoint
    by hand; tests/data/make_v3_checkpoint.py): a treadmill with its window shifted and its load ramp half
    done at t = 3. The new code restores every part from it, writes the same layout back, and continues to
    the old code's uninterrupted run (bitwise on the machine that wrote the reference; to round-off elsewhere)."""
    old = load_checkpoint(DATA / "checkpoint_v3_treadmill.pt")
    assert old["format_version"] == 3 and (old["host"]["window_columns"] > 0).all()
    cfg, series = _v3_config(tmp_path / "run.nc", resume=str(DATA / "checkpoint_v3_treadmill.pt"))
    sim = Simulation.from_config(cfg)
    h = old["host"]
    assert sim.step == old["step"] and sim.t == old["t"]
    assert np.array_equal(sim.window_columns, h["window_columns"].numpy())
    assert np.array_equal(sim.treadmill_energy, h["treadmill_energy"].numpy())
    for k in ("eps_start", "eps_applied", "ramp_work"):
        assert np.array_equal(getattr(sim, k), h[k].numpy()), k
    assert sim.ramping(), "the ramp was still going at the checkpoint"
    new = sim.checkpoint_payload()
    assert set(new) | {"format", "format_version", "torchfrac_version", "torch_version", "path"} == set(old)
    for section in ("state", "host", "series"):
        assert set(new[section]) == set(old[section]), section
        for k, v in old[section].items():
            a, b = np.asarray(new[section][k]), np.asarray(v)
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), (section, k)
    ds = sim.run()
    assert sim.run_status == "completed"
    ref = np.load(DATA / "checkpoint_v3_treadmill_reference.npz")
    assert np.array_equal(ds.time.values, ref["time"])
    upto = ds.time.values <= old["t"] + 1e-9
    for k in series:  # the samples up to the checkpoint come from it, exactly
        assert np.array_equal(ds[k].values[:, upto], ref[k][:, upto], equal_nan=True), k
        np.testing.assert_allclose(ds[k].values, ref[k], rtol=1e-5, atol=1e-6, err_msg=k)
    for k in STATE_FIELDS:
        x = getattr(sim.state, k).double()
        np.testing.assert_allclose(x.sum(dim=tuple(range(1, x.dim()))).numpy(), ref[f"state_{k}"], rtol=1e-5,
                                   atol=1e-6, err_msg=k)
    assert np.array_equal(ds.window_offset.values[:, -1], ref["window_offset"][:, -1])


def _state(B=2, ny=3, nx=4):
    g = torch.Generator().manual_seed(0)
    r = lambda *shape: torch.rand(*shape, generator=g, dtype=torch.float64) + 0.5
    return State(u=r(B, 2, ny, nx), p=r(B, 2, ny, nx), phi=r(B, 1, ny, nx), force=r(B, 2, ny, nx),
                 rate=r(B, 1, ny, nx), strain=r(B, 1, ny - 1, nx - 1), dissipated=r(B))


def _watched(B=2):
    rec = Recorder(B, dx=0.21, arrest_time=40.0)
    return SimpleNamespace(t=0.0, state=_state(B), recorder=rec, ramp_work=np.zeros(B), treadmill_energy=np.zeros(B))


def test_freeze_puts_the_chosen_members_at_rest_and_leaves_the_others():
    s = _state(3)
    out = freeze(s, np.array([False, True, False]))
    for k in STATE_FIELDS:
        a, b = getattr(out, k), getattr(s, k)
        assert torch.equal(a[[0, 2]], b[[0, 2]]), k
        assert torch.equal(a[1], torch.ones_like(a[1]) if k == "phi" else torch.zeros_like(a[1])), k


def test_the_watchdog_marks_a_non_finite_member_once_and_freezes_it(caplog):
    dog, sim = Watchdog(2, energy_warn=0.01, energy_diverged=0.5), _watched()
    assert isinstance(dog.schedule, EverySample) and dog.state_dict() == {}
    dog.check_finite(sim)
    assert (sim.recorder.status != DIVERGED).all()
    u = sim.state.u.clone()
    u[1, 0, 1, 1] = float("nan")
    sim.state, sim.t = sim.state.replace(u=u), 2.5
    with caplog.at_level("WARNING", logger="torchfrac"):
        dog.check_finite(sim)
        sim.t = 3.0
        dog.check_finite(sim)
    assert list(sim.recorder.status) == [0, DIVERGED] and np.isnan(sim.recorder.diverged_time[0])
    assert sim.recorder.diverged_time[1] == 2.5, "the first time it was seen"
    assert torch.isfinite(sim.state.u).all() and (sim.state.phi[1] == 1).all()
    assert sum("member 1 diverged" in r.message for r in caplog.records) == 1


def test_the_watchdog_warns_once_and_diverges_on_the_energy_identity(caplog):
    dog, sim = Watchdog(2, energy_warn=0.01, energy_diverged=0.5), _watched()
    dog.check_energy(sim, np.array([10.0, 10.0]))  # nothing recorded yet: no reference
    sim.recorder.series.add(0.0, {"total_energy": np.array([10.0, 10.0]), "ramp_work": np.zeros(2),
                                  "treadmill_energy": np.zeros(2)}, sim.recorder.status)
    with caplog.at_level("WARNING", logger="torchfrac"):
        for t, total in ((1.0, [10.05, 10.2]), (2.0, [10.05, 10.3]), (3.0, [10.05, 16.0])):
            sim.t = t
            dog.check_energy(sim, np.array(total))
    assert list(dog.warned) == [False, True]
    assert sum("member 1: the energy identity is off" in r.message for r in caplog.records) == 1
    assert list(sim.recorder.status) == [0, DIVERGED] and sim.recorder.diverged_time[1] == 3.0
    sim.ramp_work = np.array([0.06, 0.0])  # the ramp's work is booked: member 0's identity holds again
    dog.check_energy(sim, np.array([10.06, 1e9]))
    assert list(sim.recorder.status) == [0, DIVERGED] and sim.recorder.diverged_time[1] == 3.0, "sticky"


TINY = {"geometry": {"H": 4.41, "W": 8.4, "end_margin": 1.0}, "time": {"t_end": 2.0},
        "init": {"start": "released"}, "output": {"interval": 0.5, "progress": False}}


def test_the_sample_interval_is_whole_steps_of_dt():
    assert SampleInterval(1.0).steps(0.00175) == 571 and SampleInterval(0.5).steps(0.005) == 100
    assert SampleInterval(0.001).steps(0.005) == 1


def test_the_sampler_records_every_interval_and_its_state_dict_is_the_recorders():
    sim = Simulation.from_config({**TINY, "geometry": {**TINY["geometry"], "kind": "centered", "seed_length": 3.0}})
    sampler = sim.sampler
    assert isinstance(sampler, Sampler) and sim.recorder is sampler.recorder and sampler.watchdog is sim.watchdog
    sim.run(t_end=1.0)
    assert sim.recorder.series.time == pytest.approx([0.0, 0.5, 1.0])
    assert set(sim.recorder.series.rows) == set(sampled_names(True)) and set(sampled_names(False)) < set(
        sampled_names(True))
    assert set(sampler.probed) >= {"tip_x", "lead_x", "fork_y", "total_energy"}
    ck = sampler.state_dict()
    assert set(ck) == {"host", "series"}
    _same_sections(ck, sim.recorder.state_dict())
    other = Sampler(Recorder(1, dx=sim.grid.dx, arrest_time=40.0), Watchdog(1, 0.01, 0.5), 0.5)
    other.load_state_dict(ck)
    _same_sections(other.state_dict(), ck)


def _same_sections(a, b):
    """Two checkpoint pieces ``{section: {key: value}}`` hold the same keys and values (NaN equal to NaN)."""
    assert set(a) == set(b)
    for section in a:
        assert set(a[section]) == set(b[section]), section
        for k, v in b[section].items():
            x, y = np.asarray(a[section][k]), np.asarray(v)
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (section, k)


def test_the_snapshot_and_stream_writers_take_stream_and_recover_their_frames(tmp_path, monkeypatch):
    """Snapshots at their times (one per sample), streamed after each sample while a run goes (the end's own
    snapshot is not; the streams are kept here instead of removed beside run.nc); a resumed run's Snapshots
    read the scheduled ones back from the old run's file."""
    import xarray as xr

    from torchfrac.output.stream import RunStreams

    monkeypatch.setattr(RunStreams, "remove", RunStreams.close)

    out = {**TINY["output"], "snapshot_times": [0.5, 0.9, 1.0, 1.5], "path": str(tmp_path / "run.nc"), "plot": False}
    sim = Simulation.from_config({**TINY, "output": out})
    assert isinstance(sim.snapshots.schedule, SpecifiedTimes) and sim.streams.state_dict() == {}
    assert sim.snapshots.state_dict() == {}
    sim.run(t_end=1.0)
    assert [t for t, _ in sim.snapshots.frames] == pytest.approx([0.5, 1.0]), "0.9 and 1 served by one sample"
    with xr.open_dataset(tmp_path / "run.partial.nc") as part, \
            xr.open_dataset(tmp_path / "run.snapshots.partial.nc") as snaps:
        assert part.time.values == pytest.approx([0.0, 0.5, 1.0])
        assert snaps.snapshot_time.values == pytest.approx([0.5, 1])
        assert np.array_equal(snaps.phi.values, np.stack([f["phi"] for _, f in sim.snapshots.frames]))
    sim.run()
    assert [t for t, _ in sim.snapshots.frames] == pytest.approx([0.5, 1.0, 1.5, 2.0])
    assert sim.streams.streams is None
    with xr.open_dataset(tmp_path / "run.snapshots.partial.nc") as snaps:
        assert snaps.snapshot_time.values == pytest.approx([0.5, 1.0, 1.5])
    back = Snapshots([0.5, 0.9, 1.0, 1.5])
    back.load_state_dict(load_checkpoint(tmp_path))
    assert [t for t, _ in back.frames] == pytest.approx([0.5, 1.0, 1.5]), "the scheduled ones, not the end's"
    for (_, a), (_, b) in zip(back.frames, sim.snapshots.frames):
        assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
