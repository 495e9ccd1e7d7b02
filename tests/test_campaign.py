"""scripts/studies/campaign.py: the full-size campaign's order, and its jobs' running, resumption over stops,
side-by-side slots and archive, on tiny grids and synthetic runs."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import load_script
from test_reproduction import TINY, _campaign_run, load_campaign


def test_campaign_runs_issue_43s_jobs_in_its_order_one_member_each():
    from torchfrac.config import compose, resolve

    camp = load_campaign()
    jobs = camp.campaign()
    names = [f"{j.preset}/{j.variant}/{j.name}" for j in jobs]
    assert names[:8] == ["figS2/base/job0", "fig3a/base/job0-G2.6", "figS2/base/job1", "fig4a/base/job0-ell0.15",
                         "figS2/dt2/job0", "figS2/w150/job0", "fig4a/base/job0-ell2.9", "fig4a/base/job0-ell0.29"]
    assert names[8:12] == ["fig4a/base/job0-ell0.58", "fig4a/base/job0-ell1.45", "fig3a/dt2/job0-G2.6",
                           "fig4a/dt2/job0-ell0.15"]
    # the oscillating run in the half window, then Fig. 2 itself (W = 900 xi), then Delta 0.15
    assert names[12:15] == ["fig4a/w150/job0-ell0.58", "fig2/base/job0", "figS2/fine/job0"]
    half = compose(["experiment=fig4a", *camp.overrides(jobs[12])])
    assert abs(half.geometry.W - 150.0) <= half.grid.dx / 2 and half.geometry.H == 300.09
    assert half.material.ell0_over_xi == 0.58 and camp.job_t_end(jobs[12]) == camp.FIG4A_058_T_END
    fig2 = compose(["experiment=fig2", *camp.overrides(jobs[13])])
    assert fig2.geometry.W == 900.06 and fig2.geometry.H == 300.09 and fig2.load.G0_over_Gamma0 == 2.6
    for job in jobs[10:12]:  # the splits' checks start from their base runs' checkpoints ahead of the splits
        cfg = compose([f"experiment={job.preset}", *camp.overrides(job)])
        assert cfg.time.dt == 0.0025 and cfg.time.phi_keep == 0 and job.start == camp.SPLIT_CHECK_STARTS[job.preset]
        kept_by_hand = Path(f"/r/{job.preset}/base/{job.name}.t{job.start:g}/checkpoint.pt")
        assert job.start_checkpoints(Path("/r"))[-1] == kept_by_hand
    assert all(j.keep == (None if j.preset == "figS4" or j.variant != "base" else camp.CAMPAIGN_KEEP) for j in jobs)
    assert {j.variant for j in jobs if j.keep} == {"base"} and any(j.keep for j in jobs)
    assert camp.job_t_end(jobs[10]) == 3000.0 and camp.job_t_end(jobs[11]) == camp.FIG4A_015_CHECK_END == 2650.0
    assert names.index("figS2/fine/job0") < names.index("fig3a/base/job0-G1.8")
    assert names[-4] == "figS4/base/job0-G3" and len(set(names)) == len(names)
    for job in (jobs[0], jobs[1], jobs[3], jobs[names.index("figS2/dt2/job0")]):
        cfg = compose([f"experiment={job.preset}", *camp.overrides(job)])
        assert len(resolve(cfg).members) == 1
    assert compose(["experiment=figS2", *camp.overrides(jobs[0])]).geometry.H == 106.05
    dt2 = compose(["experiment=figS2", *camp.overrides(jobs[names.index("figS2/dt2/job0")])])
    assert dt2.time.dt == 0.0025 and dt2.time.phi_keep == 0
    w150 = compose(["experiment=figS2", *camp.overrides(jobs[names.index("figS2/w150/job0")])])
    assert abs(w150.geometry.W - 150.0) <= w150.grid.dx / 2 and w150.geometry.H == 106.05 and w150.time.dt == 0.005
    assert round(w150.geometry.W / w150.grid.dx, 6) == round(w150.geometry.W / w150.grid.dx)
    assert compose(["experiment=fig3a", *camp.overrides(jobs[1])]).load.G0_over_Gamma0 == 2.6
    run3 = compose(["experiment=figS2", *camp.overrides(jobs[2])])
    assert run3.geometry.H == 211.89 and run3.time.t_end == camp.FIGS2_H212_T_END > 6000.0
    assert camp.job_t_end(jobs[2]) == camp.FIGS2_H212_T_END and camp.job_t_end(jobs[0]) == 6000.0
    assert camp.job_t_end(jobs[8]) == camp.FIG4A_058_T_END > 3000.0 == camp.job_t_end(jobs[9])
    assert camp.job_t_end(jobs[6]) == camp.FIG4A_29_T_END > 3000.0 and jobs[6].name == "job0-ell2.9"


def test_fig4a_015s_split_check_is_the_event_check_its_archived_base_run_asks_for():
    """fig4a ell0/xi = 0.15's split check (by hand in the campaign) starts and ends where event_checks' rule puts
    the check of its archived base run (split at t = 2216 tau): the kept checkpoint at 2000, to 2650."""
    camp = load_campaign()
    archive = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "runs"
    jobs = camp.campaign()
    base = next(j for j in jobs if j.preset == "fig4a" and j.variant == "base" and j.name == "job0-ell0.15")
    check = next(j for j in jobs if j.preset == "fig4a" and j.variant == "dt2" and j.name == "job0-ell0.15")
    (auto,) = camp.event_checks([base], archive)
    assert (auto.start, camp.job_t_end(auto)) == (check.start, camp.job_t_end(check)) == (2000.0, 2650.0)
    assert camp.overrides(auto) == camp.overrides(check)


def test_a_job_an_earlier_one_computes_takes_its_archive_instead_of_running(tmp_path):
    """fig4a's ell0/xi = 0.29 member has fig3a's G0/Gamma0 = 2.6 member's config (run 2): the campaign does not
    run it again but archives run 2's series as its own, saying so; jobs that differ in physics or start are
    not twins."""
    camp = load_campaign()
    jobs = camp.campaign()
    same = camp.twins(jobs)
    by_name = {f"{j.preset}/{j.variant}/{j.name}": j for j in jobs}
    assert {f"{j.preset}/{j.variant}/{j.name}": f"{t.preset}/{t.variant}/{t.name}" for j, t in same.items()} == {
        "fig4a/base/job0-ell0.29": "fig3a/base/job0-G2.6"}
    job, twin = by_name["fig4a/base/job0-ell0.29"], by_name["fig3a/base/job0-G2.6"]
    archive = tmp_path / "archive"
    assert camp.archive_twin(job, twin, archive).startswith("not started (the same run as fig3a/base/job0-G2.6")
    d = twin.directory(archive)
    _campaign_run(d, 3000.0, None, "completed")
    (d / "run.nc").rename(d / "series.nc")
    (d / "reproduce.json").write_text(json.dumps({"complete": True, "t": 3000.0, "t_end": 3000.0,
                                                  "command": "python -m torchfrac experiment=fig3a"}))
    what = camp.archive_twin(job, twin, archive)
    assert what == "the same run as fig3a/base/job0-G2.6: its archive (complete), not run again"
    info = json.loads((job.directory(archive) / "reproduce.json").read_text())
    assert info["same_as"] == "fig3a/base/job0-G2.6" and info["command"].endswith("experiment=fig3a")
    assert (job.directory(archive) / "series.nc").read_bytes() == (d / "series.nc").read_bytes()
    assert camp.run_job(job, tmp_path / "runs", archive, None) == "done before"
    other_load = camp.Job("fig3a", 0, ("load.G0_over_Gamma0=2.2",), "base")
    assert not camp.twins([twin, dataclasses.replace(twin, variant="dt2"), other_load])


def test_runs_default_outside_the_checkout(monkeypatch, tmp_path):
    camp = load_campaign()
    monkeypatch.delenv("TORCHFRAC_RUNS", raising=False)
    assert camp.default_runs() == Path.home() / "torchfrac-runs"
    monkeypatch.setenv("TORCHFRAC_RUNS", str(tmp_path / "r"))
    assert camp.default_runs() == tmp_path / "r"


def test_a_run_that_completed_after_its_partial_archive_is_archived_whole(tmp_path):
    """A periodic archive that falls between the run's run.nc and its status.json (so it archived the finished
    series as partial) does not keep the job partial: once status.json says completed, the next archive_job
    archives it complete although run.nc is older than that archive."""
    import os
    import time

    camp = load_campaign()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.campaign()[0]
    src = job.directory(runs)
    _campaign_run(src, camp.job_t_end(job), None, "running")
    assert camp.archive_job(job, runs, archive) == "partial"
    old = time.time() - 60
    os.utime(src / "run.nc", (old, old))
    (src / "status.json").write_text(json.dumps({"run_status": "completed"}))
    assert camp.archive_job(job, runs, archive) == "complete"
    assert json.loads((job.directory(archive) / "reproduce.json").read_text())["complete"]


def test_run_job_resumes_a_stopped_job_from_its_checkpoint_and_archives_the_whole_series(tmp_path, monkeypatch):
    """A job stopped part-way (here: a run segment to t = 1 tau, which leaves run.nc and a checkpoint as a
    SIGTERM does) is archived as partial, then resumed by run_job from JOB.part to its end and archived whole."""
    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    camp = load_campaign()
    tiny = TINY
    monkeypatch.setattr(camp, "overrides", lambda job: tiny)
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.Job("griffith", 0, (), "base", snapshots=0.5, keep=0.5)
    assert job == camp.Job("griffith", 0, (), "base")  # the snapshot and keep cadences are not the job's identity
    cfg = compose(["experiment=griffith", *tiny, "output.snapshot_interval=0.5", "output.checkpoint_keep_interval=0.5"])
    cfg.output.path = str(job.directory(runs) / "run.nc")
    Simulation.from_config(cfg).run(t_end=1.0)
    assert camp.archive_job(job, runs, archive) == "partial"
    assert json.loads((job.directory(archive) / "reproduce.json").read_text())["t"] == pytest.approx(1.0)
    assert "output.snapshot_interval=0.5" in camp.command(job, runs)
    what = camp.run_job(job, runs, archive, None, archive_every=5.0)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    d = job.directory(runs)
    assert (d.with_name("job0.part") / "checkpoint.pt").is_file()
    with xr.open_dataset(d / "run.nc") as ds:
        assert ds.attrs["resumed_from"].endswith("checkpoint.pt") and ds.attrs["run_status"] == "completed"
        assert ds["snapshot_time"].values.min() > 1.0 and ds["snapshot_time"].values.max() == pytest.approx(2.0)
    # the first segment's snapshots, which the resumed run.nc does not carry, are kept beside the job
    kept = sorted(d.with_name("job0.snapshots").glob("segment*.nc"))
    assert [k.name for k in kept] == ["segment00.nc"] and not (d.with_name("job0.part") / "run.nc").exists()
    # and its kept checkpoints; the resumed run keeps its own beside it
    assert "output.checkpoint_keep_interval=0.5" in camp.command(job, runs)
    moved = sorted(p.name for p in d.with_name("job0.checkpoints").iterdir())
    assert moved == ["checkpoint-t0.5.pt", "checkpoint-t1.pt"]
    assert sorted(p.name for p in d.glob("checkpoint-t*.pt")) == ["checkpoint-t1.5.pt", "checkpoint-t2.pt"]
    with xr.open_dataset(kept[0]) as first:
        np.testing.assert_allclose(first["snapshot_time"].values[:2], [0.5, 1.0])
    info = json.loads((job.directory(archive) / "reproduce.json").read_text())
    assert info["complete"] and info["t"] == pytest.approx(2.0) and info["exit_code"] == 0
    with xr.open_dataset(job.directory(archive) / "series.nc") as kept:
        np.testing.assert_allclose(kept["time"].values, np.arange(9) * 0.25)


def test_a_restart_from_t0_keeps_the_archive_it_replaces_and_says_how_the_two_agree(tmp_path, monkeypatch):
    """A job archived partial whose RUNS is gone (a new machine) restarts from t = 0: run_job first copies the
    archive to RUNS's JOB.replaced/, and the restart's archive says in ``replaces`` how its series agrees with
    the replaced one where both reached (the report's run line carries it); a series that differs says by
    how much."""
    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", lambda job: TINY)
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.Job("griffith", 0, (), "base")
    cfg = compose(["experiment=griffith", *TINY])
    cfg.output.path = str(job.directory(runs) / "run.nc")
    Simulation.from_config(cfg).run(t_end=1.0)
    assert camp.archive_job(job, runs, archive) == "partial"
    assert camp.replaced_text(job.directory(runs), job.directory(runs) / "run.nc") is None  # none replaced
    shutil.rmtree(runs)  # a new machine: nothing to resume from
    assert not camp.resumable(job, runs) and camp.restart_text(job, archive, runs) == "; restarts from t = 0 here"
    first = {**json.loads((job.directory(archive) / "reproduce.json").read_text()), "wall_s": 60.0,
             "machine": "CPU A"}  # as the campaign's own segment would have written it
    (job.directory(archive) / "reproduce.json").write_text(json.dumps(first))
    # while the restart is behind the archive (here: before its first sample), the archived manifest stays the
    # replaced run's (no command or wall time of the restart's)
    camp.keep_replaced(job, archive, runs)
    job.directory(runs).mkdir(parents=True)
    (job.directory(runs) / "reproduce.json").write_text(json.dumps({"command": "python -m torchfrac restart",
                                                                     "wall_s": 5.0, "exit_code": None}))
    assert camp.archive_job(job, runs, archive) == "partial"
    assert json.loads((job.directory(archive) / "reproduce.json").read_text()) == first
    # the plan: the restart underway needs the rest of its run from where it got, at the replaced run's pace
    assert camp.replacing(job, first, runs)
    (job.directory(runs) / "cli.log").write_text("[2026-12-25 02:09:00,000][torchfrac][INFO] - t = 0.5 / 2 tau\n")
    assert camp.restart_text(job, archive, runs) == "; restarted from t = 0 here, at 0.5 tau"
    per_tau = first["wall_s"] / first["t"]
    assert camp.hours_left(job, archive, 1e6, runs) == pytest.approx(per_tau * (camp.job_t_end(job) - 0.5) / 3600)
    shutil.rmtree(job.directory(runs))
    what = camp.run_job(job, runs, archive, None, archive_every=5.0)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    kept = job.directory(runs).with_name("job0" + camp.REPLACED)
    assert json.loads((kept / "reproduce.json").read_text())["t"] == pytest.approx(1.0)
    assert len(list((runs / camp.START_STORE).glob("*.pt"))) == 1  # its start, for the jobs with the same one
    info = json.loads((job.directory(archive) / "reproduce.json").read_text())
    assert info["complete"] and info["replaces"].startswith("a restart from t = 0: "), info
    assert "the archive it replaced (to 1 tau, 60 s wall on CPU A)" in info["replaces"]
    assert "5 samples to t = 1 tau" in info["replaces"]
    # a replaced series whose path differs: by how much
    with xr.open_dataset(kept / "series.nc") as ds:
        moved = ds.load().assign(tip_y=ds["tip_y"] + 1e-3)
    moved.to_netcdf(kept / "moved.nc")
    (kept / "moved.nc").replace(kept / "series.nc")
    text = camp.replaced_text(job.directory(runs), job.directory(runs) / "run.nc")
    assert "tip_y to 0.001 xi" in text and "5 samples to t = 1 tau" in text, text


def test_a_check_from_a_checkpoint_starts_at_the_base_runs_kept_checkpoint_and_not_without_it(tmp_path, monkeypatch):
    """A job with ``start`` (a numerics check from a point of its base run) starts from
    RUNS/PRESET/base/JOB.tSTART/checkpoint.pt at the check's dt, carries the base run's series before it and is
    archived whole; where that checkpoint is not there it is not started (and nothing is removed)."""
    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    camp = load_campaign()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    base, check = camp.Job("griffith", 0, (), "base"), camp.Job("griffith", 0, (), "dt2", start=1.0)
    monkeypatch.setattr(camp, "overrides", lambda job: (*TINY, *(("time.dt=0.0025",) if job.variant == "dt2" else ())))
    camp.job_t_end.cache_clear()
    what = camp.run_job(check, runs, archive, None)
    assert what.startswith("not started") and "t = 1 tau" in what and "griffith/base/job0.t1" in what, what
    assert not check.directory(runs).exists() and camp.record(check, archive) is None
    assert camp.restart_text(check, archive, runs) == "; restarts from t = 1 here"  # --dry-run: from its start
    cfg = compose(["experiment=griffith", *TINY])
    cfg.output.path = str(base.directory(runs) / "run.nc")
    Simulation.from_config(cfg).run(t_end=1.0)
    kept = check.start_checkpoints(runs)[-1]  # kept by hand
    assert kept == runs / "griffith" / "base" / "job0.t1" / "checkpoint.pt"
    kept.parent.mkdir(parents=True)
    shutil.copy(base.directory(runs) / "checkpoint.pt", kept)
    what = camp.run_job(check, runs, archive, None)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    with xr.open_dataset(check.directory(runs) / "run.nc") as ds:
        assert ds.attrs["resumed_from"] == str(kept) and ds.attrs["run_status"] == "completed"
        assert yaml.safe_load(ds.attrs["config"])["time"]["dt"] == 0.0025
        np.testing.assert_allclose(ds["time"].values, np.arange(9) * 0.25)
    info = json.loads((check.directory(archive) / "reproduce.json").read_text())
    assert info["complete"] and f"resume={kept}" in info["command"] and info["wall_s"] < 600
    assert camp.run_job(check, runs, archive, None) == "done before"
    # a checkpoint the base run kept itself (output.checkpoint_keep_interval, moved to JOB.checkpoints/) serves
    for d in (check.directory(runs), check.directory(archive), kept.parent):
        shutil.rmtree(d)
    store = runs / "griffith" / "base" / "job0.checkpoints"
    store.mkdir()
    shutil.copy(base.directory(runs) / "checkpoint.pt", store / "checkpoint-t1.pt")
    assert camp.run_job(check, runs, archive, None).startswith("exit 0")
    with xr.open_dataset(check.directory(runs) / "run.nc") as ds:
        assert ds.attrs["resumed_from"] == str(store / "checkpoint-t1.pt")
    camp.job_t_end.cache_clear()


def test_a_resume_stopped_before_its_first_checkpoint_resumes_from_the_part_again(tmp_path, monkeypatch):
    """A stop in the seconds after a resume started (JOB moved to JOB.part, the new JOB without a checkpoint
    yet) does not lose the run: the next run_job resumes from JOB.part's checkpoint, not from t = 0."""
    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    camp = load_campaign()
    tiny = TINY
    monkeypatch.setattr(camp, "overrides", lambda job: tiny)
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.Job("griffith", 0, (), "base")
    camp.job_t_end.cache_clear()
    d = job.directory(runs)
    cfg = compose(["experiment=griffith", *tiny])
    cfg.output.path = str(d / "run.nc")
    Simulation.from_config(cfg).run(t_end=1.0)
    d.rename(d.with_name("job0.part"))  # what run_job does before it starts the resumed run ...
    d.mkdir()
    (d / "reproduce.log").write_text("")  # ... which was stopped before it wrote anything
    what = camp.run_job(job, runs, archive, None)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    with xr.open_dataset(d / "run.nc") as ds:
        assert ds.attrs["resumed_from"].endswith("job0.part/checkpoint.pt")
    camp.job_t_end.cache_clear()


def test_a_job_whose_end_moved_on_resumes_its_complete_run_from_the_final_checkpoint(tmp_path, monkeypatch):
    """A run archived complete to t_end = 1 tau is not done once the job's end is 2 tau (the preset's t_end moved
    on): run_job resumes it from its final checkpoint, the archive stays complete-to-1 until the longer run is
    archived whole, and the wall times add up."""
    camp = load_campaign()
    tiny = [o if not o.startswith("time.t_end=") else "time.t_end=1" for o in TINY]
    monkeypatch.setattr(camp, "overrides", lambda job: tuple(tiny))
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.Job("griffith", 0, (), "base")
    camp.job_t_end.cache_clear()
    assert camp.run_job(job, runs, archive, None).startswith("exit 0")
    assert camp.run_job(job, runs, archive, None) == "done before"
    first = json.loads((job.directory(archive) / "reproduce.json").read_text())
    assert first["complete"] and first["t_end"] == 1.0
    here = first["machine"]
    assert first["walls"] == {here: pytest.approx(first["wall_s"], abs=0.2)}
    monkeypatch.setattr(camp, "machine", lambda: "CPU B, 2 cores")  # the next segment runs on another machine
    tiny[1] = "time.t_end=2"
    camp.job_t_end.cache_clear()
    assert camp.job_t_end(job) == 2.0 and not camp.reaches(job, first)
    assert camp.archive_job(job, runs, archive) == "partial"  # complete to 1 tau, not to the job's end
    assert json.loads((job.directory(archive) / "reproduce.json").read_text())["t"] == first["t"]
    what = camp.run_job(job, runs, archive, None)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    d = job.directory(runs)
    with xr.open_dataset(d / "run.nc") as ds:
        assert ds.attrs["resumed_from"].endswith("checkpoint.pt") and ds.attrs["run_status"] == "completed"
    info = json.loads((job.directory(archive) / "reproduce.json").read_text())
    assert info["complete"] and info["t"] == pytest.approx(2.0) and info["t_end"] == 2.0
    assert info["wall_s"] > first["wall_s"]
    assert info["machine"] == "CPU B, 2 cores" and set(info["walls"]) == {here, "CPU B, 2 cores"}
    assert info["walls"][here] == pytest.approx(first["wall_s"], abs=0.2)
    assert sum(info["walls"].values()) == pytest.approx(info["wall_s"], abs=0.3)
    assert f"s on {here}, " in camp.wall_text(info) and camp.wall_text(info).endswith(" s on CPU B, 2 cores)")
    with xr.open_dataset(job.directory(archive) / "series.nc") as kept:
        np.testing.assert_allclose(kept["time"].values, np.arange(9) * 0.25)
    assert camp.run_job(job, runs, archive, None) == "done before"


def test_one_reproduce_runs_jobs_in_a_run_directory_at_a_time_and_a_stop_reaches_the_job(tmp_path):
    import signal
    import time

    camp = load_campaign()
    held = camp.lock_runs(tmp_path)
    t0 = time.monotonic()
    with pytest.raises(SystemExit, match="another reproduce.py runs jobs"):
        camp.lock_runs(tmp_path, wait=0.3)
    assert time.monotonic() - t0 >= 0.3  # it waited before giving up
    held.close()
    camp.lock_runs(tmp_path).close()
    # --status's instant look (a shared lock, camp.running_by) does not keep a campaign from starting
    import fcntl
    import threading

    peek = open(tmp_path / ".reproduce.lock")  # noqa: SIM115 - closed by the timer
    fcntl.flock(peek, fcntl.LOCK_SH)
    threading.Timer(0.3, peek.close).start()
    camp.lock_runs(tmp_path).close()
    with camp.Stop() as stop:
        procs = [subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]) for _ in range(2)]
        stop.procs.update(procs)
        t0 = time.time()
        os.kill(os.getpid(), signal.SIGTERM)
        assert [p.wait(timeout=30) for p in procs] == [-signal.SIGTERM] * 2 and time.time() - t0 < 30
        assert stop.name == "SIGTERM"


def test_slots_run_jobs_side_by_side_in_their_order_and_a_stop_starts_no_further_job(tmp_path, monkeypatch):
    import threading
    import time

    camp = load_campaign()
    log, lock, order = [], threading.Lock(), []

    def fake(job, runs, archive, stop_at, stop, threads, archive_every):
        with lock:
            log.append(("start", job.index, threads))
            order.append(f"{job.variant}/{job.index}")
        time.sleep(0.3 if job.index == 0 else 0.1)
        with lock:
            log.append(("end", job.index, threads))
        return "exit 0"

    monkeypatch.setattr(camp, "run_job", fake)
    jobs = [camp.Job("griffith", i, (f"load.G0_over_Gamma0={1.2 + 0.1 * i:g}",), "base") for i in range(4)]
    with camp.Stop() as stop:
        camp.run_jobs(jobs, tmp_path, tmp_path, None, stop, threads=1, slots=2)
    starts = [i for what, i, _ in log if what == "start"]
    assert starts == [0, 1, 2, 3] and {t for *_, t in log} == {1}
    # job 1 (0.1 s) and then 2 run beside job 0 (0.3 s): job 0 ends after 1 and 2 have started
    assert log.index(("end", 0, 1)) > log.index(("start", 2, 1))
    log.clear()
    with camp.Stop() as stop:
        stop.received = 15
        camp.run_jobs(jobs, tmp_path, tmp_path, None, stop, slots=2)
    assert log == []
    # refresh: the list as the archive asks for it when a slot is free; a job that job 0's end asks for (a
    # check, a study) runs in the same call, in its place; none is taken twice
    study = camp.Job("griffith", 0, jobs[0].job, "kink", start=1.0)
    order.clear()
    with camp.Stop() as stop:
        camp.run_jobs(jobs, tmp_path, tmp_path, None, stop, threads=1, slots=1,
                      refresh=lambda: (jobs[0], *((study,) if ("end", 0, 1) in log else ()), *jobs[1:]))
    assert order == ["base/0", "kink/0", "base/1", "base/2", "base/3"]


def test_a_running_job_has_its_manifest_from_the_start(tmp_path, monkeypatch):
    """The job's reproduce.json (command, wall time so far) is written as its run starts, so that an archive of
    the segment's stream before the first periodic note does not carry an empty manifest."""
    camp = load_campaign()
    job = camp.Job("griffith", 0, (), "base")
    seen = []

    class Proc:
        def __init__(self, cmd, **kw):
            self.cmd = cmd

        def wait(self, timeout=None):
            seen.append(json.loads((job.directory(tmp_path) / "reproduce.json").read_text()))
            return 0

        def poll(self):
            return 0

    monkeypatch.setattr(camp.subprocess, "Popen", Proc)
    assert camp.run_job(job, tmp_path, tmp_path / "archive", None).startswith("exit 0")
    assert seen and seen[0]["command"].startswith("python -m torchfrac experiment=griffith")
    assert seen[0]["exit_code"] is None and "updated" in seen[0]


def test_run_job_starts_nothing_on_a_nearly_full_disk(tmp_path, monkeypatch):
    """Below MIN_FREE_GB free in RUNS a job is not started (a checkpoint write that fails for lack of space would
    lose the run's last stretch), and the reason says how much is free."""
    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", lambda job: TINY)
    monkeypatch.setattr(camp.shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(100 * 2**30, 99 * 2**30,
                                                                                        2**30))
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    runs.mkdir()
    what = camp.run_job(camp.Job("griffith", 0, (), "base"), runs, archive, None)
    assert what.startswith("not started (disk: 1.0 GB free in") and not (runs / "griffith").exists()


def test_the_deadline_sends_one_sigterm_and_waits_for_the_run_to_stop(tmp_path, monkeypatch):
    """At the deadline run_job sends SIGTERM once and waits: a run that takes seconds to checkpoint and write
    run.nc must not get a second SIGTERM (torchfrac's "stop at once", which skips both)."""
    camp = load_campaign()
    count = tmp_path / "sigterms"
    child = ("import signal, sys, time\n"
             "n = 0\n"
             "def on(sig, frame):\n"
             "    global n\n"
             "    n += 1\n"
             "signal.signal(signal.SIGTERM, on)\n"
             "t0 = time.time()\n"
             "while not n and time.time() - t0 < 30: time.sleep(0.05)\n"
             "time.sleep(3.5)\n"
             f"open({str(count)!r}, 'w').write(str(n))\n"
             "sys.exit(143)\n")
    monkeypatch.setattr(camp, "command", lambda job, runs, resume=None, threads=None: [sys.executable, "-c", child])
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    what = camp.run_job(camp.Job("griffith", 0, (), "base"), runs, archive, time.time() + 1.0)
    assert what.startswith("exit 143"), what
    assert count.read_text() == "1"




def test_a_partial_runs_time_left_is_its_rate_so_far():
    camp = load_campaign()
    info = {"complete": False, "t": 1000.0, "t_end": 3000.0, "wall_s": 3600.0}
    assert camp.time_left(info) == pytest.approx(7200.0)
    assert camp.time_left(info, start=500.0) == pytest.approx(14400.0)  # a check counts from its start
    assert np.isnan(camp.time_left({**info, "complete": True})) and np.isnan(camp.time_left({**info, "wall_s": None}))
    assert np.isnan(camp.time_left({**info, "t": 0.0}))


def test_a_complete_straight_full_size_run_gets_kink_studies_from_its_end_ahead_of_the_next_new_job(tmp_path):
    """fig4a's ell0/xi = 2.9 member archived complete and straight: the campaign adds its kink studies (sponges
    on, then off), each from the base run's checkpoint at its end, kicked 0.5 xi there and run on 1200 tau, ahead
    of the first job after the base job that has not started; a split member, a partial archive and a run that
    keeps no checkpoints get none. They are
    studies, not numerics checks: the document's full-size side has no column for them."""
    from test_reproduction import split_straight, straight, strip

    from torchfrac.config import compose, resolve
    from torchfrac.output import write_netcdf
    from torchfrac.output.reproduction import paper_claims

    rep = load_script("reproduce")
    camp = load_campaign()
    archive, runs = tmp_path / "archive", tmp_path / "runs"
    jobs = list(camp.campaign())
    by_name = {f"{j.preset}/{j.variant}/{j.name}": j for j in jobs}
    for name, split, complete in (("fig4a/base/job0-ell2.9", False, True), ("fig4a/base/job0-ell0.58", True, True),
                                  ("fig4a/base/job0-ell1.45", False, False)):
        ds = strip([split_straight(2.6, 1, fork=1000) if split else straight(2.6, 2)], [2.6], [2.9])
        ds = ds.assign_coords(time=ds["time"].values * 3000.0 / float(ds["time"].values[-1]))
        d = by_name[name].directory(archive)
        d.mkdir(parents=True)
        write_netcdf(ds, d / "series.nc")
        end = camp.job_t_end(by_name[name])  # the job's own end (fig4a ell0/xi = 0.58: 4000 tau)
        (d / "reproduce.json").write_text(json.dumps({"complete": complete, "t": end, "t_end": end}))
    kinks = camp.kink_checks(jobs, archive)
    assert [f"{j.preset}/{j.variant}/{j.name}" for j in kinks] == ["fig4a/kink/job0-ell2.9",
                                                                   "fig4a/kink_nosponge/job0-ell2.9"]
    end = camp.job_t_end(by_name["fig4a/base/job0-ell2.9"])  # FIG4A_29_T_END
    for k, sponge in zip(kinks, (10.0, 0.0), strict=True):
        assert k.start == end and k.t_end == end + camp.KINK_RUN_FOR and k.keep is None
        cfg = compose(["experiment=fig4a", *camp.overrides(k)])
        assert (cfg.kick.offset, cfg.kick.at, cfg.material.ell0_over_xi) == (0.5, end, 2.9)
        assert cfg.geometry.sponge_strength == sponge and cfg.time.t_end == end + camp.KINK_RUN_FOR
        assert cfg.time.dt == 0.005
        resolve(compose(["experiment=fig4a", *camp.overrides(k), f"resume={tmp_path}"]))  # valid with its resume
    assert camp.twins([*jobs, *kinks]) == camp.twins(jobs)  # a kink study is no other job's run
    unkept = [dataclasses.replace(j, keep=None) if j.name == "job0-ell2.9" else j for j in jobs]
    assert camp.kink_checks(unkept, archive) == []
    names = [f"{j.preset}/{j.variant}/{j.name}" for j in camp.campaign_jobs(archive)]
    at = names.index("fig4a/base/job0-ell2.9")
    assert names[at + 1:at + 3] == ["fig4a/kink/job0-ell2.9", "fig4a/kink_nosponge/job0-ell2.9"]
    # behind the jobs after it that have started (archived: the twin, 0.58, 1.45 in progress), ahead of the next
    twin = by_name["fig4a/base/job0-ell0.29"].directory(archive)
    shutil.copytree(by_name["fig4a/base/job0-ell2.9"].directory(archive), twin)
    (twin / "reproduce.json").write_text(json.dumps({"complete": True, "t": 3000.0, "t_end": 3000.0,
                                                     "same_as": "fig3a/base/job0-G2.6"}))
    names = [f"{j.preset}/{j.variant}/{j.name}" for j in camp.campaign_jobs(archive)]
    at = names.index("fig4a/base/job0-ell1.45")
    assert names[at - 3:at + 4] == ["fig4a/base/job0-ell2.9", "fig4a/base/job0-ell0.29", "fig4a/base/job0-ell0.58",
                                    "fig4a/base/job0-ell1.45", "fig4a/kink/job0-ell2.9",
                                    "fig4a/kink_nosponge/job0-ell2.9", "fig3a/dt2/job0-G2.6"]
    shutil.rmtree(twin)
    assert camp.kink_checks([*jobs, *kinks], archive) == []  # listed already
    # where it starts: the checkpoint the base run kept at its end, or its final checkpoint once it completed there
    where = kinks[0].start_checkpoints(runs)
    assert where[0] == runs / "fig4a" / "base" / "job0-ell2.9.checkpoints" / f"checkpoint-t{end:g}.pt"
    assert runs / "fig4a" / "base" / "job0-ell2.9" / "checkpoint.pt" not in where
    status = runs / "fig4a" / "base" / "job0-ell2.9" / "status.json"
    status.parent.mkdir(parents=True)
    status.write_text(json.dumps({"run_status": "completed", "t": end}))
    assert kinks[0].start_checkpoints(runs)[-1] == status.parent / "checkpoint.pt"
    status.write_text(json.dumps({"run_status": "completed", "t": end - 500.0}))
    assert status.parent / "checkpoint.pt" not in kinks[0].start_checkpoints(runs)
    side = rep.full_side([next(c for c in paper_claims() if c.key == "lambda_gamma")], archive)
    assert not {"kink", "kink_nosponge"} & set(side.variants) and not set(kinks) & set(side.jobs)
    # a study archived already (from the run's earlier end) is not asked for again when the run's end moves on
    study = kinks[0].directory(archive)
    study.mkdir(parents=True)
    shutil.copy(by_name["fig4a/base/job0-ell2.9"].directory(archive) / "series.nc", study / "series.nc")
    (study / "reproduce.json").write_text(json.dumps({"complete": True, "t": 4200.0, "t_end": 4200.0}))
    assert [f"{j.preset}/{j.variant}/{j.name}" for j in camp.kink_checks(jobs, archive)] == [
        "fig4a/kink_nosponge/job0-ell2.9"]


def test_the_report_fits_a_campaign_kink_study_from_its_series_under_its_base_run(tmp_path):
    """A kink study the campaign ran (ARCHIVE/fig4a/kink/JOB/series.nc, partial): reproduce.py reads the kick
    from the series' config (kick.at, kick.offset, the sponges) and fits the path after it in windows of
    torchfrac.analysis.kink.WINDOW (not H/4: 75 xi at H = 300)."""
    from test_figures import run, straight

    from torchfrac.analysis import analyse_run
    from torchfrac.output import write_netcdf

    rep = load_script("reproduce")
    camp = load_campaign()
    base = next(j for j in camp.campaign() if j.name == "job0-ell2.9")
    tr = straight(2.6, 2)
    n = tr["d"].size
    time_ = np.linspace(0.0, 3900.0, n)
    t_kick = float(time_[n * 2500 // 3900])  # 1400 tau, ~130 xi after the kick: four windows of 26.5 xi
    d = tr["d"]
    d_kick = float(np.interp(t_kick, time_, d))
    after = time_ > t_kick
    tr["tip_y"] = np.where(after, 1.2 + 0.3 * np.exp(-(d - d_kick) / 30.0) * np.sin(2 * np.pi * (d - d_kick) / 6.0),
                           1.0)
    config = {"kick": {"offset": 0.5, "at": t_kick}, "geometry": {"H": 300.0, "sponge_strength": 0.0},
              "time": {"t_end": t_kick + 1600.0}}
    ds = analyse_run(run([tr], [2.6], [2.9], {"geometry": "treadmill", "H": 300.0, "W": 300.0, "dx": 0.21,
                                              "config": yaml.safe_dump(config)}, time=time_))
    study = dataclasses.replace(base, variant="kink_nosponge").directory(tmp_path)
    study.mkdir(parents=True)
    write_netcdf(ds, study / "series.nc")
    (study / "reproduce.json").write_text(json.dumps({"complete": False, "t": 3900.0, "t_end": t_kick + 1600.0}))
    (line,) = rep.kink_lines(base, tmp_path)
    assert line.startswith(f"Kink study `fig4a/kink_nosponge/job0-ell2.9`: the path kicked 0.5 xi sideways at "
                           f"t = {t_kick:.0f} tau (d = {d_kick:.0f} xi), sponges off, run on 1600 tau "
                           f"(to 3900 of {t_kick + 1600:.0f} tau): it settled 0.2 xi off its line"), line
    assert "of 26.5 xi" in line and "**decays**" in line and "rate -0.03" in line


def test_a_kink_study_job_resumes_its_base_runs_final_checkpoint_kicked_through_the_command_line(tmp_path, monkeypatch):
    """run_job of a kink study on a tiny strip: `python -m torchfrac ... kick.offset kick.at resume=` from the
    completed base run's final checkpoint, kicked there (the run's log says so), its series carrying the base
    run's before the kick."""
    from torchfrac.config import compose
    from torchfrac.simulation import Simulation

    camp = load_campaign()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    base = camp.Job("griffith", 0, (), "base")
    study = camp.Job("griffith", 0, (), "kink", start=1.0, t_end=1.5)
    monkeypatch.setattr(camp, "overrides", lambda job: (*TINY, *(
        ("kick.offset=0.3", "kick.at=1", "time.t_end=1.5") if job.variant == "kink" else ())))
    camp.job_t_end.cache_clear()
    cfg = compose(["experiment=griffith", *TINY, "time.t_end=1"])
    cfg.output.path = str(base.directory(runs) / "run.nc")
    Simulation.from_config(cfg).run()
    (base.directory(runs) / "status.json").write_text(json.dumps({"run_status": "completed", "t": 1.0}))
    what = camp.run_job(study, runs, archive, None)
    assert what.startswith("exit 0") and "archive: complete" in what, what
    assert "kicked the path 0.3 xi sideways at t = 1 tau" in (study.directory(runs) / "cli.log").read_text()
    with xr.open_dataset(study.directory(runs) / "run.nc") as ds:
        assert ds.attrs["resumed_from"] == str(base.directory(runs) / "checkpoint.pt")
        assert yaml.safe_load(ds.attrs["config"])["kick"] == {"offset": 0.3, "at": 1.0, "behind": 4.0, "ahead": 2.0}
        np.testing.assert_allclose(ds["time"].values, np.arange(7) * 0.25)
    camp.job_t_end.cache_clear()


def test_a_fresh_start_stopped_in_its_relaxation_goes_on_from_its_saved_start(tmp_path, monkeypatch):
    """A fresh job stopped during its static relaxation leaves no checkpoint, only start.pt (torchfrac.start_file):
    run_job starts it afresh in a new directory but hands the run that file, which it reads (here one that is
    not a readable start, so the run says so and relaxes afresh), and counts the stopped segment's wall time."""
    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", lambda job: TINY)
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    job = camp.Job("griffith", 0, (), "base")
    d = job.directory(runs)
    d.mkdir(parents=True)
    (d / "reproduce.log").write_text("stopped in the relaxation\n")
    (d / "start.pt").write_bytes(b"not a start")
    (d / "reproduce.json").write_text(json.dumps({"wall_s": 700.0, "machine": "CPU A", "exit_code": 143}))
    what = camp.run_job(job, runs, archive, None)
    assert what.startswith("exit 0"), what
    info = json.loads((d / "reproduce.json").read_text())
    assert info["wall_s"] > 700.0 and info["walls"]["CPU A"] == 700.0 and len(info["walls"]) == 2, info
    assert "is not a readable saved start" in (d / "reproduce.log").read_text()
    assert not d.with_name("job0.start.pt").exists()
    assert not (d / "start.pt").exists() and (d / "checkpoint.pt").is_file()  # the checkpoint supersedes it
    camp.job_t_end.cache_clear()


def test_the_plan_gives_each_job_its_hours_left_from_the_archived_rates(tmp_path, monkeypatch):
    """``hours_left``: 0 for a complete job, a partial one's at its own rate so far, a job not started at the slot
    rate (the median of the archived jobs' own node-steps per wall second) plus its fresh start's relaxation, a
    check that starts from a checkpoint without one."""
    from torchfrac.config import compose

    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", lambda job: TINY)
    camp.job_t_end.cache_clear()
    archive = tmp_path / "archive"
    done, part, fresh = (camp.Job("griffith", i, (), "base") for i in range(3))
    check = camp.Job("griffith", 3, (), "dt2", start=1.0)
    t_end = camp.job_t_end(done)
    for job, t, wall in ((done, t_end, 100.0), (part, t_end / 4, 60.0)):
        d = job.directory(archive)
        d.mkdir(parents=True)
        (d / "series.nc").write_bytes(b"")
        (d / "reproduce.json").write_text(json.dumps({"complete": t == t_end, "t": t, "t_end": t_end, "wall_s": wall}))
    nodes, steps = camp.node_steps(done)
    assert nodes > 1000 and steps == pytest.approx(t_end / compose(["experiment=griffith", *TINY]).time.dt)
    rate = camp.slot_rate([done, part, fresh], archive)
    assert rate == pytest.approx(statistics.median([nodes * steps / 100.0, nodes * steps / 4 / 60.0]))
    assert camp.hours_left(done, archive, rate) == 0.0
    assert camp.hours_left(part, archive, rate) == pytest.approx(3 * 60.0 / 3600.0)
    setup = camp.START_SECONDS_PER_NODE * nodes
    assert camp.hours_left(fresh, archive, rate) == pytest.approx((nodes * steps / rate + setup) / 3600.0)
    c_nodes, c_steps = camp.node_steps(check)
    assert c_steps == pytest.approx(steps * (t_end - 1.0) / t_end)
    assert camp.hours_left(check, archive, rate) == pytest.approx(c_nodes * c_steps / rate / 3600.0)
    # the rate of the jobs that ran on this CPU where any did, else all of them
    info = json.loads((done.directory(archive) / "reproduce.json").read_text())
    (done.directory(archive) / "reproduce.json").write_text(json.dumps({**info, "machine": "CPU A, 2 cores"}))
    assert camp.slot_rate([done, part, fresh], archive, "CPU A, 2 cores") == pytest.approx(nodes * steps / 100.0)
    assert camp.slot_rate([done, part, fresh], archive, "CPU B, 2 cores") == pytest.approx(rate)
    # a job whose segments ran on two machines is no one machine's rate
    mixed = {**info, "machine": "CPU A, 2 cores", "walls": {"CPU B, 2 cores": 40.0, "CPU A, 2 cores": 60.0}}
    (done.directory(archive) / "reproduce.json").write_text(json.dumps(mixed))
    assert camp.slot_rate([done, part, fresh], archive, "CPU A, 2 cores") == pytest.approx(rate)
    camp.job_t_end.cache_clear()


def _tiny_overrides(job) -> tuple[str, ...]:
    """The campaign's overrides on the tiny griffith grid: its end where the job sets one, dt/2 for a dt2 check."""
    return (*TINY, *((f"time.t_end={job.t_end:g}",) if job.t_end is not None else ()),
            *(("time.dt=0.0025",) if job.variant == "dt2" else ()))


def _archived(job, archive: Path, t: float, t_end: float, wall: float = 60.0) -> None:
    d = job.directory(archive)
    d.mkdir(parents=True)
    (d / "series.nc").write_bytes(b"")
    (d / "reproduce.json").write_text(json.dumps({"complete": t >= t_end, "t": t, "t_end": t_end, "wall_s": wall}))


def test_walls_per_machine_and_their_text():
    """A manifest's wall seconds per machine: its ``walls``, else its whole wall_s on its one machine."""
    camp = load_campaign()
    assert camp.walls({"wall_s": 9615.4, "machine": "CPU A"}) == {"CPU A": 9615.4}
    assert camp.walls({"wall_s": None}) == {} and camp.walls({}) == {}
    assert camp.wall_text({"wall_s": 9615.4, "machine": "CPU A"}) == "9615 s wall on CPU A"
    assert camp.wall_text({}) == "nan s wall on ?"
    two = {"wall_s": 12000.0, "machine": "CPU B", "walls": {"CPU A": 9000.0, "CPU B": 3000.0}}
    assert camp.walls(two) == {"CPU A": 9000.0, "CPU B": 3000.0}
    assert camp.wall_text(two) == "12000 s wall (9000 s on CPU A, 3000 s on CPU B)"


def test_on_a_new_machine_a_check_follows_its_base_runs_rerun_to_its_start_and_restarts_go_last(tmp_path, monkeypatch):
    """RUNS without the kept checkpoints (a new machine): a check from t = 1 of its base run (archived complete) is
    preceded by the base run's rerun to t = 1 (not archived); a partial job with nothing to resume from goes last
    where its restart adds under a third of its run; otherwise a base run's keeps its place in the order, even
    ahead of a check whose rerun has begun, and another variant's keeps its place among the jobs not started,
    behind that check; where RUNS has the checkpoints, the order is the campaign's."""
    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", _tiny_overrides)
    camp.job_t_end.cache_clear()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    base, part, fresh, near = (camp.Job("griffith", i, (), "base") for i in range(4))
    check = camp.Job("griffith", 0, (), "dt2", start=1.0)
    _archived(base, archive, 2.0, 2.0)
    _archived(part, archive, 0.5, 2.0)
    _archived(near, archive, 1.5, 2.0)
    assert camp.restart_gain(part, {"t": 0.5}) == pytest.approx(0.75)
    assert camp.restart_gain(near, {"t": 1.5}) == pytest.approx(0.25) and 0.25 < camp.RESTART_MIN_GAIN
    assert camp.restart_gain(check, {"t": 1.5}) == pytest.approx(0.5)
    jobs = [base, near, check, fresh]
    rerun = camp.rerun_to_start(check)
    assert rerun.directory(runs) == runs / "griffith" / "base" / "job0.t1" and not rerun.archived
    assert rerun.t_end == 1.0 and rerun.start is None and rerun.keep is None
    assert rerun.directory(runs) / "checkpoint.pt" in check.start_checkpoints(runs)
    assert camp.on_this_machine(jobs, archive, runs) == (base, rerun, check, fresh, near)
    assert camp.on_this_machine([base, near, part, check, fresh], archive, runs) == (base, part, rerun, check,
                                                                                      fresh, near)
    rerun_part = rerun.directory(runs).with_name(rerun.directory(runs).name + ".part")
    rerun_part.mkdir(parents=True)
    (rerun_part / "checkpoint.pt").write_bytes(b"")  # the rerun begun (stopped): resumable, but a base run's
    # restart that adds most of its run stays ahead of it (the longest job first)
    assert camp.on_this_machine([base, near, part, check, fresh], archive, runs) == (base, part, rerun, check,
                                                                                      fresh, near)
    w150 = dataclasses.replace(part, variant="w150")  # another variant's restart waits behind the begun rerun
    _archived(w150, archive, 0.5, 2.0)
    assert camp.on_this_machine([base, near, w150, check, fresh], archive, runs) == (base, rerun, check, w150,
                                                                                      fresh, near)
    # the plan counts what is left of a rerun from where it got: its stop's status, its running segment's log
    whole = camp.hours_left(rerun, archive, 1e6, runs)
    assert whole == pytest.approx(camp.hours_left(rerun, archive, 1e6)) and whole > 0
    (rerun_part / "status.json").write_text(json.dumps({"run_status": "stopped", "t": 0.5}))
    assert camp.reached_in(rerun.directory(runs)) == 0.5
    nodes, steps = camp.node_steps(rerun)
    assert camp.hours_left(rerun, archive, 1e6, runs) == pytest.approx(nodes * steps * 0.5 / 1e6 / 3600.0)
    rerun.directory(runs).mkdir(parents=True)
    (rerun.directory(runs) / "cli.log").write_text(
        "[2026-12-25 02:09:00,000][torchfrac][INFO] - t = 0.75 / 1 tau, v = 0.9\n")
    assert camp.reached_in(rerun.directory(runs)) == 0.75
    assert camp.hours_left(rerun, archive, 1e6, runs) == pytest.approx(nodes * steps * 0.25 / 1e6 / 3600.0)
    shutil.rmtree(rerun.directory(runs))
    shutil.rmtree(rerun_part)
    jobs = [base, part, check, fresh]
    assert camp.campaign_jobs(archive) == camp.campaign()  # the report's list: no rerun, the campaign's order
    # the plan: the restart's whole run at its own rate (a quarter in 60 s), the rerun's at the slot rate
    assert camp.hours_left(part, archive, 1e6) == pytest.approx(3 * 60.0 / 3600.0)
    assert camp.hours_left(part, archive, 1e6, runs) == pytest.approx(4 * 60.0 / 3600.0)
    (part.directory(runs)).mkdir(parents=True)
    (part.directory(runs) / "checkpoint.pt").write_bytes(b"")
    assert camp.hours_left(part, archive, 1e6, runs) == pytest.approx(3 * 60.0 / 3600.0)
    assert camp.on_this_machine(jobs, archive, runs) == (base, part, rerun, check, fresh)
    # a running rerun's periodic checkpoint (no status.json yet) or a stopped one's (not at t = 1) is no start
    rerun.directory(runs).mkdir(parents=True)
    (rerun.directory(runs) / "reproduce.json").write_text(json.dumps({"command": "python -m torchfrac"}))
    (rerun.directory(runs) / "checkpoint.pt").write_bytes(b"")
    assert rerun.directory(runs) / "checkpoint.pt" not in check.start_checkpoints(runs)
    assert camp.on_this_machine(jobs, archive, runs) == (base, part, rerun, check, fresh)
    (rerun.directory(runs) / "status.json").write_text(json.dumps({"run_status": "stopped", "t": 0.5}))
    assert rerun.directory(runs) / "checkpoint.pt" not in check.start_checkpoints(runs)
    (rerun.directory(runs) / "status.json").write_text(json.dumps({"run_status": "completed", "t": 1.0}))
    assert rerun.directory(runs) / "checkpoint.pt" in check.start_checkpoints(runs)
    assert camp.on_this_machine(jobs, archive, runs) == (base, part, check, fresh)
    (rerun.directory(runs) / "status.json").unlink()
    kept = runs / "griffith" / "base" / "job0.checkpoints" / "checkpoint-t1.pt"
    kept.parent.mkdir(parents=True)
    kept.write_bytes(b"")
    assert camp.on_this_machine(jobs, archive, runs) == (base, part, check, fresh)
    # a base run not archived to the check's start: no rerun, the check waits (run_job: not started)
    shutil.rmtree(kept.parent)
    shutil.rmtree(base.directory(archive))
    _archived(base, archive, 0.5, 2.0)
    assert rerun not in camp.on_this_machine(jobs, archive, runs)
    camp.job_t_end.cache_clear()


def test_on_a_new_machine_a_check_archived_near_its_end_goes_last_with_its_rerun(tmp_path, monkeypatch):
    """A check archived to 1.8 of its 1-2 run (a restart adds a fifth, under RESTART_MIN_GAIN) goes last, after
    its base run's rerun, behind a job not started and a base run's restart; once the rerun has begun, the pair
    keeps its place."""
    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", _tiny_overrides)
    camp.job_t_end.cache_clear()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    base, part, fresh = (camp.Job("griffith", i, (), "base") for i in range(3))
    check = camp.Job("griffith", 0, (), "dt2", start=1.0)
    _archived(base, archive, 2.0, 2.0)
    _archived(part, archive, 0.5, 2.0)
    _archived(check, archive, 1.8, 2.0)
    assert camp.restart_gain(check, {"t": 1.8}) == pytest.approx(0.2) and 0.2 < camp.RESTART_MIN_GAIN
    rerun = camp.rerun_to_start(check)
    assert camp.on_this_machine([base, check, part, fresh], archive, runs) == (base, part, fresh, rerun, check)
    rerun_part = rerun.directory(runs).with_name(rerun.directory(runs).name + ".part")
    rerun_part.mkdir(parents=True)
    (rerun_part / "checkpoint.pt").write_bytes(b"")
    assert camp.on_this_machine([base, check, part, fresh], archive, runs) == (base, rerun, check, part, fresh)
    camp.job_t_end.cache_clear()


def test_a_check_runs_after_its_base_runs_rerun_in_the_same_call_from_its_final_checkpoint(tmp_path, monkeypatch,
                                                                                          capsys):
    """Two slots: one reruns the base run to the check's start (its series not archived), the other does not
    take the check meanwhile; the check then starts from the rerun's final checkpoint, in the same call, and is
    archived whole, its series to t = 1 the rerun's, which is the archived base run's bitwise (same machine)."""
    camp = load_campaign()
    monkeypatch.setattr(camp, "overrides", _tiny_overrides)
    camp.job_t_end.cache_clear()
    runs, archive = tmp_path / "runs", tmp_path / "archive"
    base, check = camp.Job("griffith", 0, (), "base"), camp.Job("griffith", 0, (), "dt2", start=1.0)
    assert camp.run_job(base, runs, archive, None, threads=1).startswith("exit 0")
    shutil.rmtree(runs)  # a new machine: the archive only
    rerun = camp.rerun_to_start(check)
    capsys.readouterr()
    with camp.Stop() as stop:
        camp.run_jobs([base, rerun, check], runs, archive, None, stop, threads=1, slots=2,
                      refresh=lambda: camp.on_this_machine([base, check], archive, runs))
    assert "griffith/base/job0.t1: exit 0" in (log := capsys.readouterr().out), log
    assert "(rerun identical to the archived base run over 5 samples to t = 1 tau)" in log, log
    assert camp.completed(rerun.directory(runs)) and not rerun.directory(archive).exists()
    assert camp.run_job(rerun, runs, archive, None) == "done before"
    info = json.loads((check.directory(archive) / "reproduce.json").read_text())
    assert info["complete"] and f"resume={rerun.directory(runs) / 'checkpoint.pt'}" in info["command"]
    assert info["start"].startswith("the base run rerun from t = 0 to 1 tau on this machine (")
    assert info["start"].endswith("identical to the archived base run over 5 samples to t = 1 tau"), info["start"]
    with xr.open_dataset(check.directory(runs) / "run.nc") as ds, \
            xr.open_dataset(rerun.directory(runs) / "run.nc") as first:
        assert ds.attrs["resumed_from"] == str(rerun.directory(runs) / "checkpoint.pt")
        np.testing.assert_allclose(ds["time"].values, np.arange(9) * 0.25)
        np.testing.assert_array_equal(ds["tip_x"].isel(time=slice(0, 5)).values, first["tip_x"].values)
    camp.job_t_end.cache_clear()


def test_status_gives_each_running_jobs_reach_pace_and_hours_left(tmp_path):
    """``reproduce.py --status`` (``live``): a job whose segment has not ended, from its cli.log's progress lines;
    an ended job and an earlier segment (JOB.part) are not listed; without a campaign holding RUNS, or with no
    progress line for 15 minutes, the job is marked stopped."""
    from datetime import datetime

    camp = load_campaign()
    runs = tmp_path / "runs"
    lines = "".join(f"[2026-12-25 02:{10 + k:02d}:00,123][torchfrac][INFO] - t = {100 + 8 * k:.1f} / 1500.0 tau: "
                    f"[0] x=160.0 v=0.90 (x in xi, v in c_s)\n" for k in range(4))
    for name, code in (("fig3a/base/job0-G2.6", None), ("fig3a/base/job0-G2.6.part", None), ("figS2/base/job0", 0)):
        d = runs / name
        d.mkdir(parents=True)
        (d / "reproduce.json").write_text(json.dumps({"command": "python -m torchfrac", "exit_code": code}))
        (d / "cli.log").write_text("[2026-12-25 02:09:00,000][torchfrac][INFO] - job job0: torch threads 1\n" + lines)
    (runs / "fig4a" / "dt2" / "job0-ell0.15").mkdir(parents=True)
    (runs / "fig4a" / "dt2" / "job0-ell0.15" / "reproduce.json").write_text(json.dumps({"exit_code": None}))
    relaxing = runs / "fig4a" / "base" / "job0-ell1.45"
    relaxing.mkdir(parents=True)
    (relaxing / "reproduce.json").write_text(json.dumps({"exit_code": None}))
    (relaxing / "cli.log").write_text(
        "[2026-12-25 02:09:00,000][torchfrac][INFO] - job job0: torch threads 1\n"
        "[2026-12-25 02:11:00,000][torchfrac][INFO] - init: relaxing the start: after 2 relaxation(s) of phi, "
        "40 V-cycles, the last one's largest phi change 0.012, 120 s so far\n")
    at = datetime(2026, 12, 25, 2, 14)
    out = camp.live(runs, now=at)
    assert out == ["campaign: not running (no reproduce.py holds RUNS)",
                   ("fig3a/base/job0-G2.6: t = 124 of 1500 tau at 02:13:00, 7.50 s/tau over the last 24 tau, ~2.9 h "
                    "left at that pace (stopped)"),
                   ("fig4a/base/job0-ell1.45: setting up, at 02:11:00: relaxing the start: after 2 relaxation(s) of "
                    "phi, 40 V-cycles, the last one's largest phi change 0.012, 120 s so far"),
                   "fig4a/dt2/job0-ell0.15: setting up (no progress line yet)"]
    lock = camp.lock_runs(runs)
    try:
        out = camp.live(runs, now=at)
        assert out[0].startswith("campaign: running, pid ") and out[1].endswith("at that pace")
        assert camp.live(runs, now=datetime(2026, 12, 25, 3, 0))[1].endswith("(stopped: no progress line since then)")
    finally:
        lock.close()
    assert camp.running_by(runs) is None


def test_the_report_says_a_checks_archive_from_an_earlier_start_is_not_compared_from_the_new_one(tmp_path):
    """A check whose start moved (fig4a 0.15's, from t = 1056 to 2000 tau) keeps its earlier archive until the new
    check archives: the report's line under it says so, instead of comparing it with the base run from the new
    start (which it never reached)."""
    rep, camp = load_script("reproduce"), load_campaign()
    real = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "runs"
    check = next(j for j in camp.campaign() if j.variant == "dt2" and j.name == "job0-ell0.15")
    base = dataclasses.replace(check, variant="base", start=None, t_end=None)
    for job in (base, check):
        shutil.copytree(job.directory(real), job.directory(tmp_path))
    info = {"command": "python -m torchfrac ...", "t": 1732.0, "t_end": 2700.0, "wall_s": 10096.6,
            "start": "the base run rerun from t = 0 to 1056 tau on this machine"}
    (check.directory(tmp_path) / "reproduce.json").write_text(json.dumps(info))
    (line,) = rep.base_lines(check, check.directory(tmp_path) / "series.nc", tmp_path)
    assert "earlier start" in line and "to 1056 tau" in line and "t = 2000 tau" in line, line
