"""The full-size campaign's jobs and their running: issue 43's order (:func:`campaign`), each job's command, its
resumption over stops, side-by-side slots, and the archive of its series (scripts/studies/reproduce.py runs
them with ``--campaign`` and writes the document from the archive). A job is one ``python -m torchfrac`` run:

    python -m torchfrac experiment=PRESET [job overrides] [variant overrides] hydra.run.dir=RUNS/PRESET/VARIANT/JOB

Long jobs. RUNS (``--runs``) defaults to ``$TORCHFRAC_RUNS``, else ``~/torchfrac-runs``: outside the checkout, so
that a job outlives it. A job whose ``status.json`` says completed is not run again; one that stopped early (its
checkpoint there) is moved to ``JOB.part`` and resumed from it. A run checkpoints every
``output.checkpoint_interval`` tau and every ``output.checkpoint_wall_interval`` s of wall time, so a stop
without warning loses at most ~10 minutes. ``--deadline MIN`` starts no job after MIN minutes and stops a running
one then with SIGTERM (it checkpoints; the next call resumes it); so does a SIGTERM or SIGINT to this script.
``--background`` starts the same command detached (its log: RUNS/reproduce.log) and returns; one reproduce.py
runs jobs in RUNS at a time (a lock file there); ``--slots N`` runs N of its jobs side by side, in their order, each
with cores / N threads. Each job's ``reproduce.json`` keeps its command, wall time (s,
summed over resumes, updated every ``--archive-every`` s) and the machine.

The archive (``--archive``, default ``docs/reproduction/runs``, kept in git): every ``--archive-every`` s while
a job runs, at each stop and at completion, the job's series so far (its run.nc, or while it has none its
``run.partial.nc`` stream, without the field snapshots; never the checkpoint) and manifest go to
``PRESET/VARIANT/JOB/`` ``series.nc`` and ``reproduce.json``, the manifest saying whether the run is complete
and how far it got (``t``, ``t_end``). A completed archived job is not run again, so the runs of several
sessions (and machines) add up; a partial one is resumed (from its checkpoint where RUNS still has it, else
from the start) and its archive replaced once the new run reaches further. The document is written from the
archive.

Checks from a point of a run. A base run keeps a checkpoint every :attr:`Job.keep` tau (``checkpoint-tT.pt``,
moved to ``JOB.checkpoints/`` as its segments are removed); a job with a ``start`` (a numerics check) starts
from the base run's checkpoint at that time instead of t = 0 (:meth:`Job.start_checkpoints`), and
:func:`event_checks` adds one for each complete H = W = 300 xi base run with an onset or a split, and
:func:`kink_checks` two kink studies (``kick.*`` at the resume) from the end of each such run that ran straight.
A job whose run an earlier job computes already (:func:`twins`) takes that job's archive instead of running.
"""

from __future__ import annotations

import dataclasses
import fcntl
import functools
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]

from torchfrac import start_file
from torchfrac.callbacks.writers import KEPT_CHECKPOINT, KEPT_CHECKPOINTS
from torchfrac.config import compose, resolve, sweep_jobs
from torchfrac.geometry import grid_from_lengths
from torchfrac.interrupt import StopOnSignals
from torchfrac.output.collect import open_run, without_snapshots
from torchfrac.output.figures import Member, members
from torchfrac.output.netcdf import write_netcdf
from torchfrac.output.reproduction import VARIANTS, event_time
from torchfrac.progress import cpu_model

RUNS_ENV = "TORCHFRAC_RUNS"
"""The environment variable naming the default run directory root."""

ARCHIVE_EVERY = 600.0
"""Seconds between the archiving of a running job's series so far (``--archive-every``)."""
_ARCHIVING = threading.Lock()


def default_runs() -> Path:
    """``$TORCHFRAC_RUNS``, else ``~/torchfrac-runs``: outside the checkout, which a later session lays anew."""
    env = os.environ.get(RUNS_ENV)
    return Path(env).expanduser() if env else Path.home() / "torchfrac-runs"


@dataclass(frozen=True)
class Job:
    """One run: ``preset``'s sweep job ``index`` (its overrides ``job``) under numerics ``variant``; ``label``
    names its directory (default ``job<index>``; a campaign job that runs one member of a batch preset names the
    member, e.g. ``job0-G2.6``)."""

    preset: str
    index: int
    job: tuple[str, ...]
    variant: str
    label: str = ""
    snapshots: float | None = field(default=None, compare=False)
    """tau between field snapshots (``output.snapshot_interval``, free to change on resume; campaign jobs:
    :data:`CAMPAIGN_SNAPSHOTS`), each run segment's kept in ``JOB.snapshots/`` when the next resume starts."""
    keep: float | None = field(default=None, compare=False)
    """tau between the checkpoints kept (``output.checkpoint_keep_interval``, free to change on resume; the
    campaign's base runs: :func:`_keep`), each run segment's moved to ``JOB.checkpoints/`` as ``checkpoint-tT.pt``
    before the segment is removed: where a later check (:attr:`start`) can start from."""
    t_end: float | None = None
    """tau the job runs to where that is not its preset's ``time.t_end`` (a longer end resumes a complete run
    from its final checkpoint)."""
    start: float | None = None
    """tau of the base run's checkpoint a numerics check starts from while it has no checkpoint of its own
    (:meth:`start_checkpoints`): a check from a point ahead of the event it checks, where one from t = 0 would
    cost the whole base run again. The series up to ``start`` is the base run's (the checkpoint carries it)."""
    archived: bool = field(default=True, compare=False)
    """Whether the job's series goes to the archive; False for a base run's rerun to a check's start
    (:func:`rerun_to_start`), whose one product is its final checkpoint, on this machine (done: its status.json
    says completed)."""

    @property
    def name(self) -> str:
        return self.label or f"job{self.index}"

    def directory(self, runs: Path) -> Path:
        return runs / self.preset / self.variant / self.name

    def start_checkpoints(self, runs: Path) -> list[Path]:
        """Where the base run's checkpoint at ``start`` tau may be, in RUNS/PRESET/base/ (the same machine's RUNS
        only): kept by the run (:attr:`keep`) in ``JOB.checkpoints/`` or still in ``JOB/``, as
        ``checkpoint-tSTART.pt``, or kept by hand as ``JOB.tSTART/checkpoint.pt`` (a copy of
        ``JOB.part/checkpoint.pt`` after a stop at that time), or there as the final checkpoint of a
        :func:`rerun_to_start` that completed at ``start``. Empty without ``start``."""
        if self.start is None:
            return []
        base, kept = runs / self.preset / "base", KEPT_CHECKPOINT.format(t=self.start)
        where = [base / f"{self.name}.checkpoints" / kept, base / self.name / kept]
        # kept by hand (a directory no campaign run wrote: no reproduce.json), or a rerun_to_start's final one
        # (its periodic checkpoints while it runs are earlier states, and a stop may leave no status.json)
        by_hand = base / f"{self.name}.t{self.start:g}"
        if not (by_hand / "reproduce.json").exists() or _completed_at(by_hand, self.start):
            where.append(by_hand / "checkpoint.pt")
        if _completed_at(base / self.name, self.start):  # a complete base run's final checkpoint (a study from its end)
            where.append(base / self.name / "checkpoint.pt")
        return where


def _completed_at(directory: Path, t: float) -> bool:
    """Whether the run in ``directory`` completed at ``t`` tau (its status.json), so that its checkpoint.pt is
    the state at t."""
    try:
        status = json.loads((directory / "status.json").read_text())
    except (OSError, ValueError):
        return False
    return status.get("run_status") == "completed" and abs(float(status.get("t", math.nan)) - t) < 1e-6


FIGS2_H212_T_END = 10000.0
"""tau figS2's H = 211.89 xi strip (run 3) runs to, past the preset's 6000: at H = 106.05 xi the band widened at
d ~ 6 H and the path oscillated from d ~ 10 H; run 3's band widened at 5.9 H (t ~ 5100), so an onset at ~10 H
(d ~ 2100 xi) comes at t ~ 8600, and 10000 leaves ~350 xi of path after it, as run 1 had 460 xi for A and lambda."""

FIG4A_058_T_END = 4000.0
"""tau fig4a's ell0/xi = 0.58 member runs to, past the preset's 3000: straight at 0.93 c_s, its band widened at
t = 2868 (d = 696 xi), 130 tau before the preset's end, and its path's wiggle grew from 3e-4 to 8e-3 xi over
the last 1000 tau. After such a widening the other full-size strips split within 60-140 tau (fig4a 0.15, run 2)
or began to oscillate ~1500 tau later (run 1): what this one does next is its result (~1.2 h more in a slot)."""

FIG4A_29_T_END = 5000.0
"""tau fig4a's ell0/xi = 2.9 member runs to, past the preset's 3000 (resumed from its final checkpoint): straight
at 0.95 c_s to 3000, its kick decayed in both kink studies, but in both the path's own wiggle grew again over
their last ~300 tau (t = 3900-4200, d ~ 1000-1070 xi) from ~2e-3 to 7e-3 xi, lambda ~ 22 xi, as 0.58's did
before its onset at d = 806 xi: whether it is unstable with a slow growth is the unkicked run's answer (~2.4 h
more in a slot). Archived to 4674 tau (d = 1194 xi): its own wiggle rose to ~2e-3 xi by d ~ 440 xi (t ~ 1850)
and stayed at 0.8-3.0e-3 xi over the 750 xi (2800 tau) since, 1.8e-3 in its last windows: neither grown nor
decayed. The preset's end is behind it; the 326 tau left cost a restart from t = 0 on a new machine, so it runs
last (:data:`RESTART_MIN_GAIN`)."""

CAMPAIGN_KEEP = 250.0
"""tau between the campaign jobs' kept checkpoints: a check of an event (a split, an onset) can start from
within 250 tau ahead of it (~1 h at dt/2 on 2 M nodes, where from t = 0 it costs the whole run again); 26-74 MB
each, 0.3-1.8 GB a job."""



def _keep(preset: str, variant: str = "base") -> float | None:
    """A campaign job's :attr:`Job.keep`: :data:`CAMPAIGN_KEEP` for a base run, but none for figS4's centred
    cracks (6 M nodes, 220 MB a checkpoint), whose rows need no check from a point of the run, nor for a
    numerics check (nothing starts from a check)."""
    return None if preset == "figS4" or variant != "base" else CAMPAIGN_KEEP


CAMPAIGN_SNAPSHOTS = 100.0
"""tau between the campaign jobs' field snapshots (phi, strain energy, u): the path's history in the material
(where the band widens, when side branches form) that the series cannot give; 7-17 MB each at 0.7-2 M nodes."""


SPLIT_CHECK_STARTS = {"fig3a": 1482.0, "fig4a": 2000.0}
"""tau of the base runs' checkpoints the tip-split checks start from. Run 2's (split at t = 2568, band widening
from 2430): its stop checkpoint (``JOB.part``) at 1482, the latest kept ahead of the split before the base runs
kept one every :data:`CAMPAIGN_KEEP`; that check followed the base run (d within 0.05 xi) to t = 2470 and split at
2546, so what set the split lay in its last ~100 tau. fig4a ell0/xi = 0.15's (split at 2216, widening from 2156):
its kept checkpoint at 2000, by :func:`event_checks`' rule (the latest kept :data:`EVENT_LEAD` or more ahead of
the event) since the fourteenth session, once its check had to start again on a new machine: from the base
run's stop checkpoint at 1056 it cost a 1.5 h rerun and 6.8 h of check in one slot, from 2000 ~2.8 h and ~2.4 h.
Its first check, from 1056, followed the base run to t = 1732 (tip_x within 0.027 xi, tip_y 1.1e-4 xi; its
archive to 1732 is in git's history, ddba267)."""

FIG4A_015_CHECK_END = 2650.0
"""tau fig4a 0.15's split check runs to: :data:`EVENT_AFTER` past its base run's split at 2216, rounded up to
50 tau, as :func:`event_checks` does (its first check ran to 2700)."""


def _sweep_job(preset: str, index: int, variant: str = "base", t_end: float | None = None) -> Job:
    """A campaign job: the preset's sweep job ``index`` (to ``t_end`` tau where given)."""
    return Job(preset, index, tuple(sweep_jobs(preset)[index]), variant, snapshots=CAMPAIGN_SNAPSHOTS,
               keep=_keep(preset, variant), t_end=t_end)


def _member_job(preset: str, key: str, value: float, variant: str = "base", t_end: float | None = None,
                start: float | None = None) -> Job:
    """A campaign job: one member of a batch preset (``key=value`` in place of the preset's list), to ``t_end``
    tau and from the base run's checkpoint at ``start`` tau where given."""
    short = {"load.G0_over_Gamma0": "G", "material.ell0_over_xi": "ell"}[key]
    return Job(preset, 0, (f"{key}={value:g}",), variant, f"job0-{short}{value:g}", snapshots=CAMPAIGN_SNAPSHOTS,
               keep=_keep(preset, variant), t_end=t_end, start=start)


@functools.cache
def campaign() -> tuple[Job, ...]:
    """The full-size campaign of issue 43 in its order (the issue's run numbers in brackets):

    - figS2 at H = 106.05 xi [1]; fig3a's G0/Gamma0 = 2.6 member [2]; figS2 at H = 211.89 xi [3], to
      :data:`FIGS2_H212_T_END`; fig4a's ell0/xi = 0.15 member [4];
    - run 1's checks [5], ahead of fig4a's other members because run 1 was the one full-size crack that
      oscillated and its onset counts only once checked: dt/2 without the breaking-rate limit, then a W = 150 xi
      window (the issue's cost halving, used only where it agrees with the paper's W; also the test of whether
      waves from the window's ends set the onset);
    - fig4a's other members [4], ell0/xi = 2.9 first (the second point of lambda against Gamma/mu); its 0.29
      member is run 2 (:func:`twins`); its 0.58 member to :data:`FIG4A_058_T_END`, its 2.9 member to
      :data:`FIG4A_29_T_END`;
    - the checks of the two tip-splits where the paper oscillates (run 2, fig4a's ell0/xi = 0.15): dt/2 without
      the breaking-rate limit from the base runs' last checkpoints ahead of the splits
      (:data:`SPLIT_CHECK_STARTS`; ~3 h each, ~5 h from t = 0); :func:`campaign_jobs` adds the checks of later
      events after them;
    - fig4a's ell0/xi = 0.58 member in a W = 150 xi window, to its base run's end: the first full-size crack that
      oscillates, so the comparison that decides whether fig3a's and fig3b's other loads may run in the window
      half the paper's (the issue's cost halving; figS2's W = 150 check was of a steady crack);
    - Fig. 2 itself (H = 300, W = 900 xi, G0/Gamma0 = 2.6): run 2's H and load in the paper's Fig. 2 / S1
      window, three times run 2's; whether run 2's split, where the paper's Fig. 2 oscillates, is the shorter
      window's (~13 h in one slot);
    - Delta = 0.15 xi [5, "if the budget allows": four times run 1's cost];
    - fig3a's other loads, fig3b's [6]; figS4's loads, G0/Gamma0 = 3 first [7: the centred crack's Gamma(v)].

    Batch presets run one member per job."""
    G, ell = "load.G0_over_Gamma0", "material.ell0_over_xi"
    return (_sweep_job("figS2", 0), _member_job("fig3a", G, 2.6), _sweep_job("figS2", 1, t_end=FIGS2_H212_T_END),
            _member_job("fig4a", ell, 0.15), _sweep_job("figS2", 0, "dt2"), _sweep_job("figS2", 0, "w150"),
            _member_job("fig4a", ell, 2.9, t_end=FIG4A_29_T_END), _member_job("fig4a", ell, 0.29),
            _member_job("fig4a", ell, 0.58, t_end=FIG4A_058_T_END), _member_job("fig4a", ell, 1.45),
            _member_job("fig3a", G, 2.6, "dt2", start=SPLIT_CHECK_STARTS["fig3a"]),
            _member_job("fig4a", ell, 0.15, "dt2", t_end=FIG4A_015_CHECK_END, start=SPLIT_CHECK_STARTS["fig4a"]),
            _member_job("fig4a", ell, 0.58, "w150", t_end=FIG4A_058_T_END), _sweep_job("fig2", 0), _sweep_job("figS2", 0, "fine"),
            *(_member_job("fig3a", G, g) for g in (1.8, 2.2, 3.0)),
            *(_member_job("fig3b", G, g) for g in (2.0, 2.5, 3.0, 3.5)),
            *(_member_job("figS4", G, g) for g in (3.0, 2.0, 4.0, 6.0)))


EVENT_CHECK_PRESETS = ("fig3a", "fig3b", "fig4a")
"""The presets whose full-size base runs get a numerics check of their first event (:func:`event_checks`): the
H = W = 300 xi strips, where a check from t = 0 costs 4 h."""


def _finished_runs(jobs: Sequence[Job], archive: Path, presets: Sequence[str]) -> Iterator[tuple[Job, Member]]:
    """(job, its member) for each base job of ``presets`` among ``jobs`` that keeps checkpoints (:attr:`Job.keep`)
    and is archived complete (its own run, not a twin's) with one member (torchfrac.output.figures.Member, its
    series loaded): the runs whose results ask for a check or a study from a point of them."""
    for job in jobs:
        if job.variant != "base" or job.preset not in presets or not job.keep:
            continue
        rec = record(job, archive)
        if rec is None or not reaches(job, rec[1]) or rec[1].get("same_as"):
            continue
        with open_run(rec[0], load=True) as ds:
            ms = members({"run": ds})
        if len(ms) == 1:
            yield job, ms[0]


EVENT_LEAD, EVENT_AFTER = 150.0, 400.0
"""tau: an event check starts from the latest kept checkpoint at least EVENT_LEAD ahead of the event and runs
to EVENT_AFTER past it (a dt/2 check of run 1 moved its onset by 400 tau), within the base run's end."""


def event_checks(jobs: Sequence[Job], archive: Path, lead: float = EVENT_LEAD,
                 after: float = EVENT_AFTER) -> list[Job]:
    """The dt/2 checks (without the breaking-rate limit) of the base runs of :data:`EVENT_CHECK_PRESETS` among
    ``jobs`` that are archived complete, one member each, with an event (their onset or split,
    :func:`torchfrac.output.reproduction.event_time`) and no dt/2 check in ``jobs`` already: each from the base
    run's kept checkpoint (every :attr:`Job.keep` tau; a run that keeps none gets no check) ``lead`` or more
    ahead of the event, to ``after`` past it. A run's own regime, checked as the standards ask, without a
    person adding the job."""
    checked = {(j.preset, j.name) for j in jobs if j.variant == "dt2"}  # a w150 or kink run is no check of the event
    out = []
    for job, member in _finished_runs(jobs, archive, EVENT_CHECK_PRESETS):
        if (job.preset, job.name) in checked:
            continue
        t_event = event_time(member)
        start = math.floor((t_event - lead) / job.keep) * job.keep if math.isfinite(t_event) else 0.0
        if start > 0:
            t_end = min(job_t_end(job), math.ceil((t_event + after) / 50.0) * 50.0)
            out.append(dataclasses.replace(job, variant="dt2", start=start, t_end=t_end, keep=None))
    return out


KINK_PRESETS = EVENT_CHECK_PRESETS
"""The presets whose straight full-size base runs get kink studies (:func:`kink_checks`)."""

KINK_VARIANTS = ("kink", "kink_nosponge")
"""The kink studies of a straight run: sponges on, then off (torchfrac.output.reproduction.VARIANTS)."""

KINK_RUN_FOR = 1200.0
"""tau a kink study runs past the kick: ~320 xi of crack at 0.95 c_s (c_s = 0.28 xi/tau), 12 windows of
torchfrac.analysis.kink.WINDOW, so that a fitted envelope changing by less than 1.2x (``flat``) bounds |rate|
below ~6e-4 / xi (an e-folding length over ~1600 xi, longer than the paper's strips ran); ~1.5-2 h in one slot on
2 M nodes. Run 1's studies (H = 106 xi) ran 600-800 tau."""

def kink_checks(jobs: Sequence[Job], archive: Path, run_for: float = KINK_RUN_FOR) -> list[Job]:
    """Issue 43's question of a straight crack at the paper's size, asked of each base run of
    :data:`KINK_PRESETS` among ``jobs`` archived complete with one member whose regime is ``straight`` (no onset,
    no split) and no kink study in ``jobs`` already: the :data:`KINK_VARIANTS`, each from the base run's
    checkpoint at its end (kept there, :attr:`Job.keep`; a run that keeps none gets none), kicked and run on
    ``run_for`` tau. Whether the kick decays or grows is the answer (torchfrac.analysis.kink.kick_response).
    A run's studies are run once: one archived already (from an earlier end of a run whose end moved on since)
    is not asked for again."""
    have = {(j.preset, j.name, j.variant) for j in jobs}
    out = []
    for job, member in _finished_runs(jobs, archive, KINK_PRESETS):
        if member.regime != "straight" or math.isfinite(event_time(member)):
            continue
        start = job_t_end(job)
        out += [dataclasses.replace(job, variant=v, start=start, t_end=start + run_for, keep=None)
                for v in KINK_VARIANTS if (job.preset, job.name, v) not in have
                and record(dataclasses.replace(job, variant=v), archive) is None]
    return out


def campaign_jobs(archive: Path, runs: Path | None = None) -> tuple[Job, ...]:
    """:func:`campaign` with the checks its archive asks for: the :func:`kink_checks` of each straight run ahead
    of the first job after it that has not started (nothing archived; a straight crack at the paper's size asks
    its question first, but a job in progress, stopped with the last call, is finished first), and the
    :func:`event_checks` right after their base runs, ahead of every job after those (started or not): an
    event's check is short (~550 tau past its start, ~1.5 h at dt/2 on 2 M nodes) and what its finished run is
    reported as (an onset, v_c, lambda) waits on it.

    With ``runs`` (the jobs to run on this machine), :func:`on_this_machine`: a check whose start checkpoint
    RUNS lacks is preceded by its base run's rerun to that start, and a partial job that would restart from
    t = 0 for little of its run goes last."""
    jobs = list(campaign())
    for check in event_checks(jobs, archive):
        at = jobs.index(next(j for j in jobs if (j.preset, j.name, j.variant) == (check.preset, check.name, "base")))
        jobs.insert(at + 1, check)
    kinks = kink_checks(jobs, archive)
    for run in dict.fromkeys(next(j for j in jobs if (j.preset, j.name, j.variant) == (k.preset, k.name, "base"))
                             for k in kinks):
        i = jobs.index(run)
        at = next((k for k in range(i + 1, len(jobs)) if record(jobs[k], archive) is None), len(jobs))
        jobs[at:at] = [k for k in kinks if (k.preset, k.name) == (run.preset, run.name)]
    return tuple(jobs) if runs is None else on_this_machine(jobs, archive, runs)


def resumable(job: Job, runs: Path) -> bool:
    """Whether RUNS holds what the job goes on from: its own checkpoint (``JOB/`` or ``JOB.part/``), else, for a
    check (:attr:`Job.start`), the base run's at its start."""
    d = job.directory(runs)
    if (d / "checkpoint.pt").is_file() or (d.with_name(d.name + ".part") / "checkpoint.pt").is_file():
        return True
    return job.start is not None and any(p.is_file() for p in job.start_checkpoints(runs))


def rerun_to_start(check: Job) -> Job:
    """The base run of ``check`` again, from t = 0 to the check's start, in ``base/JOB.tSTART/`` (one of
    :meth:`Job.start_checkpoints`), not archived: its final checkpoint is the one the check starts from, where
    RUNS lacks the kept one (a new machine's). The same command to an earlier end, so the same state at
    ``start`` to round-off: another CPU's vector code and reductions differ in the last bits, which the path may
    amplify (:func:`rerun_agreement` says by how much)."""
    base = dataclasses.replace(check, variant="base", start=None)
    return dataclasses.replace(base, label=f"{check.name}.t{check.start:g}", t_end=check.start, keep=None,
                               snapshots=None, archived=False)


def series_agreement(old_path: Path, new, what: str) -> str:
    """How the series ``new`` (a path or an open dataset) agrees with the one in ``old_path`` (``what`` it is, in
    words) over the samples both hold: the largest difference in tip_x, tip_y (xi) and total_energy (relative
    to its largest), or where they are identical, so."""
    try:
        with open_run(old_path) as old:
            b = open_run(new) if isinstance(new, (str, Path)) else new
            try:
                t = np.intersect1d(np.round(old["time"].values, 9), np.round(b["time"].values, 9))
                x, y = old.sel(time=t, method="nearest"), b.sel(time=t, method="nearest")
                worst = {k: float(np.nanmax(np.abs(x[k].values - y[k].values), initial=0.0))
                         for k in ("tip_x", "tip_y")}
                e_x, e_y = x["total_energy"].values, y["total_energy"].values
                worst["total_energy"] = (float(np.nanmax(np.abs(e_x - e_y), initial=0.0))
                                         / (float(np.nanmax(np.abs(e_x), initial=0.0)) or 1.0))
            finally:
                if b is not new:
                    b.close()
    except (OSError, ValueError, KeyError) as e:
        return f"no comparison ({type(e).__name__}: {e})"
    span = f"{len(t)} samples to t = {t[-1]:g} tau" if len(t) else "no common samples"
    if len(t) and not any(worst.values()):
        return f"identical to {what} over {span}"
    return (f"against {what} over {span}: tip_x to {worst['tip_x']:.2g} xi, tip_y to "
            f"{worst['tip_y']:.2g} xi, total_energy to {worst['total_energy']:.2g} of its largest")


def rerun_agreement(rerun: Job, archive: Path, runs: Path) -> str:
    """How the completed rerun's series (:func:`rerun_to_start`) agrees with its base run's archived one
    (:func:`series_agreement`); what the check's start rests on."""
    base = record(dataclasses.replace(rerun, label=rerun.name.rsplit(".t", 1)[0], t_end=None), archive)
    if base is None or not completed(rerun.directory(runs)):
        return "no comparison (no archived base run or no completed rerun)"
    return series_agreement(base[0], rerun.directory(runs) / "run.nc", "the archived base run")


REPLACED = ".replaced"
"""``RUNS/PRESET/VARIANT/JOB.replaced/``: the archived series (series.nc, reproduce.json) that a restart from
t = 0 (:func:`on_this_machine`: RUNS had nothing to resume from) will replace, copied there by :func:`run_job`
as the restart begins, so that the restart's archive says how the two runs agree where both reached
(``replaces`` in its manifest, :func:`replaced_text`): the same command on another CPU, or from a start
relaxed on another thread count."""


def keep_replaced(job: Job, archive: Path, runs: Path) -> None:
    """The job's archived series into RUNS's ``JOB.replaced/`` (:data:`REPLACED`) before a restart from t = 0."""
    rec = record(job, archive)
    if rec is None:
        return
    keep = job.directory(runs).with_name(job.directory(runs).name + REPLACED)
    keep.mkdir(parents=True, exist_ok=True)
    shutil.copy2(rec[0], keep / "series.nc")
    (keep / "reproduce.json").write_text(json.dumps(rec[1], indent=1))


def replacing(job: Job, info: dict, runs: Path) -> bool:
    """Whether RUNS holds a restart from t = 0 of the job that has not yet replaced its archive (manifest
    ``info``): its ``JOB.replaced/`` (:data:`REPLACED`) holds the archive's t."""
    return _behind(job.directory(runs), info)


def _behind(src: Path, info: dict) -> bool:
    """:func:`replacing` for the job's run directory ``src``."""
    replaced = _manifest(src.with_name(src.name + REPLACED))
    return bool(replaced) and replaced.get("t") == info.get("t")


def replaced_text(src: Path, new) -> str | None:
    """What a restart's series ``new`` (path or dataset) says of the archived one it replaces (``JOB.replaced/``
    beside ``src``, the job's run directory); None where it replaces none."""
    old = src.with_name(src.name + REPLACED)
    if not (old / "series.nc").is_file():
        return None
    info = _manifest(old)
    what = (f"the archive it replaced (to {float(info.get('t') or math.nan):g} tau, {wall_text(info)})")
    return "a restart from t = 0: " + series_agreement(old / "series.nc", new, what)


RERUN_NOTE = "rerun.json"
"""What a completed :func:`rerun_to_start` leaves beside its final checkpoint: its :func:`rerun_agreement`, wall
time (s) and machine."""


def _rerun_note(job: Job, resume: Path | None, runs: Path) -> str | None:
    """The manifest's ``start`` of a check that starts from its base run's rerun (:func:`rerun_to_start`): where
    its start came from and how the rerun agreed with the archived base run; None for any other start."""
    if job.start is None or resume is None or resume.parent != rerun_to_start(job).directory(runs):
        return None
    try:
        info = json.loads((resume.parent / RERUN_NOTE).read_text())
    except (OSError, ValueError):
        info = {}
    return (f"the base run rerun from t = 0 to {job.start:g} tau on this machine "
            f"({float(info.get('wall_s') or math.nan):.0f} s wall on {info.get('machine', '?')}), "
            f"{info.get('agreement', 'its agreement with the archived base run not recorded')}")


RESTART_MIN_GAIN = 1.0 / 3.0
"""The share of its run a restart from t = 0 must add past its archived series to keep its place in the order
(:func:`on_this_machine`): fig4a's ell0/xi = 1.45 member, archived to 1842 of 3000 tau, adds 39 % of a run the
issue's run 4 needs to its end; 2.9, archived to 4674 of 5000 tau (past the preset's 3000), adds 7 %, for the
cost of the whole run."""


def restart_gain(job: Job, info: dict) -> float:
    """The share of the job's run (from its start) a restart from t = 0 adds past its archived manifest ``info``."""
    t0, t_end = job.start or 0.0, job_t_end(job)
    return (t_end - max(float(info.get("t") or 0.0), t0)) / (t_end - t0) if t_end > t0 else 0.0


def on_this_machine(jobs: Sequence[Job], archive: Path, runs: Path) -> tuple[Job, ...]:
    """The order of ``jobs`` for the machine whose run directory is ``runs``:

    - a check (:attr:`Job.start`) not archived complete whose start checkpoint RUNS lacks (a new machine: kept
      checkpoints stay on the machine that ran the base run) comes after its base run's :func:`rerun_to_start`,
      where the base run is archived to at least that start (e.g. fig3a's dt/2 check from t = 1482: ~2 h of
      rerun and ~3.7 h of check in one slot, where the check from t = 0 costs ~8 h); where the check's archive
      leaves it less than :data:`RESTART_MIN_GAIN` of its run (from its start) and the rerun has not begun, the
      pair goes last, with the other restarts (fig3a's dt/2 check, archived to 2606 of 1482-3000 tau, past its
      split at 2546: 26 % more, for the rerun and the check again);
    - a job archived partial (or complete to an earlier end) that RUNS has nothing to resume from would restart
      from t = 0: the whole run again, for what it adds past its archived series. Where that is at least
      :data:`RESTART_MIN_GAIN` of its run (:func:`restart_gain`), the restart is mostly new work. A base run's
      (the issue's run itself, which its checks and kink studies follow) then keeps its place in the campaign's
      order, ahead of the later jobs even where RUNS can go on from those: the longest job first, so that with
      two slots it runs beside the first of them (fig4a's 1.45, ~8 h from t = 0 here, beside fig3a's dt/2
      check, where after both checks it would end ~4 h later). Another variant's keeps its place among the jobs
      not started, behind every job RUNS can go on from (resumable, or a check whose rerun has begun: the work
      already done there, lost on a machine change, goes first). The others go last, in their order, behind
      the jobs that add new runs."""
    out, waiting, restarts = [], [], []
    for job in jobs:
        rec = record(job, archive)
        done = rec is not None and reaches(job, rec[1])
        if done or resumable(job, runs):
            out.append(job)
        elif job.start is not None:
            base = record(dataclasses.replace(job, variant="base", start=None), archive)
            pair = [job]
            if base is not None and float(base[1].get("t") or 0.0) >= job.start - 1e-9:
                pair.insert(0, rerun_to_start(job))
            if rec is not None and restart_gain(job, rec[1]) < RESTART_MIN_GAIN and not resumable(pair[0], runs):
                restarts += pair
                continue
            if not resumable(pair[0], runs):
                out += waiting
                waiting = []
            out += pair
        elif rec is not None and restart_gain(job, rec[1]) >= RESTART_MIN_GAIN:
            if job.variant == "base":
                out += [*waiting, job]
                waiting = []
            else:
                waiting.append(job)
        elif rec is not None:
            restarts.append(job)
        else:
            out += [*waiting, job]
            waiting = []
    return tuple(out + waiting + restarts)


def restart_text(job: Job, archive: Path, runs: Path) -> str:
    """What ``--dry-run`` adds to a partial job's line on this machine: "; restarts from t = T here" where RUNS
    has nothing to resume it from (T its start: 0, or a check's base-run checkpoint), "; restarted from t = 0
    here, at T tau" for a restart underway (:func:`replacing`), else nothing."""
    rec = record(job, archive)
    if rec is not None and replacing(job, rec[1], runs):
        return f"; restarted from t = 0 here, at {reached_in(job.directory(runs)):g} tau"
    return f"; restarts from t = {job.start or 0.0:g} here" if not resumable(job, runs) else ""


def machine() -> str:
    """The CPU model and core count, and the GPU where torch sees one."""
    text = f"{cpu_model()}, {os.cpu_count()} cores"
    try:
        import torch

        if torch.cuda.is_available():
            text += f", {torch.cuda.get_device_name(0)}"
    except ImportError:
        pass
    return text


def walls(info: dict) -> dict[str, float]:
    """Wall seconds per :func:`machine` of a job's manifest: its ``walls`` (written since 2026-12-25, one entry per
    machine its segments ran on), else its whole ``wall_s`` on its ``machine`` (an older manifest, or a check kept
    by hand); empty where it gives no wall time."""
    if isinstance(info.get("walls"), dict):
        return {str(k): float(v) for k, v in info["walls"].items()}
    wall = float(info.get("wall_s") or 0.0)
    return {str(info.get("machine", "?")): wall} if wall > 0 else {}


def wall_text(info: dict) -> str:
    """The manifest's wall time and where it ran: "9615 s wall on CPU A", or for a job whose segments ran on more
    than one machine "12000 s wall (9000 s on CPU A, 3000 s on CPU B)"."""
    per = walls(info)
    total = float(info.get("wall_s") or sum(per.values()) or math.nan)
    if len(per) <= 1:
        return f"{total:.0f} s wall on {next(iter(per), info.get('machine', '?'))}"
    return f"{total:.0f} s wall ({', '.join(f'{w:.0f} s on {m}' for m, w in per.items())})"


def job_config(job: Job):
    """The composed config of the job's preset and sweep overrides (before the variant)."""
    return compose([f"experiment={job.preset}", *job.job])


@functools.cache
def overrides(job: Job) -> tuple[str, ...]:
    """The job's overrides and its variant's, the variant winning where both set a key, and its ``t_end``."""
    cfg = job_config(job)
    extra = VARIANTS[job.variant].overrides(float(cfg.geometry.H), float(cfg.geometry.W), float(cfg.grid.dx),
                                            float(cfg.time.dt))
    merged = {o.split("=", 1)[0]: o for o in job.job}
    merged.update({o.split("=", 1)[0]: o for o in extra})
    if job.t_end is not None:
        merged["time.t_end"] = f"time.t_end={job.t_end:g}"
    if VARIANTS[job.variant].study and job.start is not None:  # the kick at the checkpoint it starts from
        merged["kick.at"] = f"kick.at={job.start:g}"
    return tuple(merged.values())


@functools.cache
def job_t_end(job: Job) -> float:
    """The job's end time (tau): its preset's ``time.t_end`` under its overrides. A run archived complete to an
    earlier end (the preset's end moved on since) is resumed from its final checkpoint to this one."""
    return float(compose([f"experiment={job.preset}", *overrides(job)]).time.t_end)


def reaches(job: Job, info: dict) -> bool:
    """Whether an archived manifest is of a complete run to the job's end (manifests without t_end are)."""
    t_end = float(info.get("t_end", math.inf))
    return is_complete(info) and (math.isnan(t_end) or t_end >= job_t_end(job) - 1e-9)


def command(job: Job, runs: Path, resume: Path | None = None, threads: int | None = None) -> list[str]:
    """The job's ``python -m torchfrac`` command; ``threads`` adds ``solver.threads``, the job's ``snapshots``
    ``output.snapshot_interval`` and its ``keep`` ``output.checkpoint_keep_interval`` (all free to change on
    resume)."""
    cmd = [sys.executable, "-m", "torchfrac", f"experiment={job.preset}", *overrides(job),
           *([f"output.snapshot_interval={job.snapshots:g}"] if job.snapshots else []),
           *([f"output.checkpoint_keep_interval={job.keep:g}"] if job.keep else []),
           *([f"solver.threads={threads}"] if threads else []), f"hydra.run.dir={shown(job.directory(runs))}"]
    return [*cmd, f"resume={shown(resume)}"] if resume else cmd


def _reach(ds) -> tuple[float, float]:
    """(t reached, t_end) in tau of a run's dataset (t_end from its stored config; NaN where it has none)."""
    t = float(ds["time"].values[-1]) if ds.sizes.get("time") else float("nan")
    try:
        t_end = float(yaml.safe_load(str(ds.attrs.get("config", ""))).get("time", {}).get("t_end"))
    except (AttributeError, TypeError, ValueError, yaml.YAMLError):
        t_end = float("nan")
    return t, t_end


def archive_job(job: Job, runs: Path, archive: Path) -> str | None:
    """Copy the run's series so far (run.nc, else the run.partial.nc stream, of the job's directory or of its
    ``.part`` predecessor, whichever reaches further; snapshots dropped) and its manifest to the archive, where
    that is complete or reaches further than what is archived. Returns the archive's state: ``complete``,
    ``partial`` or None (nothing archived). One archiving at a time (jobs run side by side; HDF5 is not
    thread-safe)."""
    with _ARCHIVING:
        return _archive_job(job, runs, archive)


def _archive(job: Job, runs: Path, archive: Path) -> str | None:
    """:func:`archive_job`, or for a job not archived (:attr:`Job.archived`) its state in RUNS: ``complete``
    where its run completed there, else None."""
    if job.archived:
        return archive_job(job, runs, archive)
    return "complete" if completed(job.directory(runs)) else None


def _archive_job(job: Job, runs: Path, archive: Path) -> str | None:
    src, dst = job.directory(runs), job.directory(archive)
    series = dst / "series.nc"
    have = _manifest(dst) if series.is_file() else None
    if have is not None and reaches(job, have) and (
            not completed(src) or series.stat().st_mtime >= (src / "run.nc").stat().st_mtime):
        if completed(src):
            _refresh_manifest(src, dst)
        return "complete"
    part = src.with_name(src.name + ".part")
    sources = [src / "run.nc"] if completed(src) else [
        d / f for d in (src, part) for f in ("run.nc", "run.partial.nc") if (d / f).is_file()]
    if have is not None and not (completed(src) and not have.get("complete", True)):
        # only what changed since it was archived; but a run that has completed since its partial archive (run.nc
        # may be older than that archive: a periodic archive between run.nc and status.json) is archived whole
        sources = [p for p in sources if p.stat().st_mtime > series.stat().st_mtime]
    best = None
    for path in sources:
        try:
            ds = open_run(path)
        except (OSError, ValueError, KeyError) as e:  # a stream with no sample yet, a file cut short
            print(f"reproduce: {shown(path)} not archived ({type(e).__name__}: {e})", file=sys.stderr)
            continue
        t, t_end = _reach(ds)
        if best is None or t > best[1]:
            best = (path, t, t_end, ds)
    if best is None:
        if have is not None:
            _refresh_manifest(src, dst)
        return None if have is None else "complete" if reaches(job, have) else "partial"
    path, t, t_end, ds = best
    complete = completed(path.parent) and path.name == "run.nc"
    if have is not None and (not complete or t_end < job_t_end(job) - 1e-9) and t <= float(have.get("t", -math.inf)):
        return "complete" if reaches(job, have) else "partial"
    kept = without_snapshots(ds)
    what = "the series" if complete else f"the series so far (to t = {t:g} of {t_end:g} tau)"
    kept.attrs["history"] = (str(ds.attrs.get("history", "")).rstrip("\n") + "\n"
                             f"{datetime.now(UTC):%Y-%m-%dT%H:%M:%SZ} scripts/studies/reproduce.py: archived {what} of "
                             f"{path.name} (snapshots dropped)").lstrip("\n")
    dst.mkdir(parents=True, exist_ok=True)
    write_netcdf(kept, series)  # atomically
    manifest = {**_manifest(path.parent), "complete": complete, "t": t, "t_end": t_end,
                "run_status": str(ds.attrs.get("run_status", ""))}
    if (replaces := replaced_text(src, ds)) is not None:
        manifest["replaces"] = replaces
    (dst / "reproduce.json").write_text(json.dumps(manifest, indent=1))
    return "complete" if reaches(job, manifest) else "partial"


def _refresh_manifest(src: Path, dst: Path) -> None:
    """The run directory's newer reproduce.json (wall time, exit code) into the archived manifest, which keeps
    what it says of the archived series (complete, t, t_end, run_status); not while the run directory holds a
    restart from t = 0 that has not yet replaced the archive (its ``JOB.replaced/`` of the same t)."""
    mine, kept = src / "reproduce.json", dst / "reproduce.json"
    if mine.is_file() and (not kept.is_file() or mine.stat().st_mtime > kept.stat().st_mtime):
        have = _manifest(dst)
        if _behind(src, have):  # a restart (run_job) behind the run archived: its command and wall time are
            return  # not that series'
        series_keys = {k: have[k] for k in ("complete", "t", "t_end", "run_status", "replaces") if k in have}
        kept.write_text(json.dumps({**_manifest(src), **series_keys}, indent=1))


def record(job: Job, archive: Path) -> tuple[Path, dict] | None:
    """The archived series file of a job and its manifest (complete or partial); None where the job has not been
    archived."""
    d = job.directory(archive)
    return (d / "series.nc", _manifest(d)) if (d / "series.nc").is_file() else None


def is_complete(info: dict) -> bool:
    """Whether an archived manifest is of a complete run (manifests from before partial archives are)."""
    return bool(info.get("complete", True))


def reach_text(info: dict) -> str:
    """'to 2400 of 4000 tau' for a partial archive's manifest, '' for a complete one."""
    if is_complete(info):
        return ""
    return f"to {float(info.get('t', float('nan'))):.0f} of {float(info.get('t_end', float('nan'))):.0f} tau"


def time_left(info: dict, start: float | None = None) -> float:
    """Wall seconds a partial archive's run still needs to its end at its rate so far: (t_end - t) over
    (t - ``start``) / wall_s, the rate over all its segments (set-up and one-slot or two-slot windows included);
    NaN where the manifest does not say (complete, no wall time, no progress)."""
    t, t_end, wall = (float(info.get(k) or math.nan) for k in ("t", "t_end", "wall_s"))
    done = t - (start or 0.0)
    if is_complete(info) or not (wall > 0 and done > 0 and t_end >= t):
        return math.nan
    return (t_end - t) * wall / done


START_STORE = ".starts"
"""``RUNS/.starts/``: the campaign's start store (torchfrac.start_file.STORE_ENV, unless the environment sets
one): a finished start relaxation is kept there by its key, so the jobs with the same start take it instead of
relaxing again. fig3b's four loads and fig4a's ell0/xi = 1.45 member relax the same preload (G0/Gamma0 = 0.9;
~11 min each on the 2.05 M nodes here with init.seed_max_cycles, 26 min before it), fig3a's loads and fig4a's
0.29 member another; 50 MB a start at 2 M nodes."""

START_SECONDS_PER_NODE = 3.2e-4
"""Wall seconds per grid node of a fresh start's static relaxation on one thread beside the campaign's two jobs
(fig4a ell0/xi = 1.45, 2.05 M nodes: 19 relaxations, 88 V-cycles, 639 s on the 2-core Zen 3 VM, 2026-12-25,
with ``init.seed_max_cycles``; the slowest full-size start measured, docs/notes/full-size-start-relaxation.md):
the plan's estimate of a fresh job's set-up (:func:`hours_left`)."""


def config_work(overrides: Sequence[str]) -> tuple[int, int, int]:
    """(members, nodes per member, steps to ``time.t_end``) of the run these overrides compose."""
    cfg = compose(list(overrides))
    nodes = grid_from_lengths(float(cfg.geometry.H), float(cfg.geometry.W), float(cfg.grid.dx)).n_cells
    return len(resolve(cfg).members), nodes, round(cfg.time.t_end / cfg.time.dt)


def node_steps(job: Job) -> tuple[float, float]:
    """(nodes x members, steps) of the job from its start (:attr:`Job.start`, else t = 0) to its end."""
    members, nodes, steps = config_work([f"experiment={job.preset}", *overrides(job)])
    return float(nodes * members), steps * (1.0 - (job.start or 0.0) / job_t_end(job))


def slot_rate(jobs: Sequence[Job], archive: Path, here: str | None = None) -> float:
    """Node-steps per wall second of one campaign slot: the median over the archived jobs of ``jobs`` (their own
    steps over their wall time, set-up included; twins left out) that ran on ``here`` alone (a :func:`machine`
    text; :func:`walls`) where there are any, else over all of them; NaN where none is archived. A slot on a Zen 3 VM runs at
    ~0.65x a Zen 5 one's (docs/performance.md)."""
    rates, mine = [], []
    for job in jobs:
        rec = record(job, archive)
        if rec is None or rec[1].get("same_as"):
            continue
        info = rec[1]
        t, wall = float(info.get("t") or math.nan), float(info.get("wall_s") or math.nan)
        nodes, steps = node_steps(job)
        done = (t - (job.start or 0.0)) / (job_t_end(job) - (job.start or 0.0))
        if wall > 0 and done > 0:
            rates.append(nodes * steps * done / wall)
            if here is not None and set(walls(info)) == {here}:
                mine.append(rates[-1])
    return statistics.median(mine or rates) if rates else math.nan


def hours_left(job: Job, archive: Path, rate: float, runs: Path | None = None) -> float:
    """Wall hours the job still needs in one slot: a partial archive's at its own rate so far
    (:func:`time_left`), a job not started at ``rate`` node-steps/s plus its fresh start's relaxation
    (:data:`START_SECONDS_PER_NODE`; none for a job that starts from a checkpoint); 0 for a complete one. With
    ``runs``, a partial job that RUNS has nothing to resume from (:func:`resumable`) restarts: its whole run at
    its own rate, or where that restart is underway (:func:`replacing`) the rest from where it got
    (:func:`reached_in`); and a job not archived (:attr:`Job.archived`) needs none where it completed there, the rest of
    its run from the time it reached there (:func:`reached_in`) where it began."""
    rec = record(job, archive)
    if (rec is not None and reaches(job, rec[1])) or (not job.archived and runs and completed(job.directory(runs))):
        return 0.0
    if not job.archived and runs is not None and (t := reached_in(job.directory(runs))) > 0.0:
        nodes, steps = node_steps(job)
        t0 = job.start or 0.0
        return nodes * steps * max(0.0, job_t_end(job) - t) / (job_t_end(job) - t0) / rate / 3600.0
    restart = rec is not None and runs is not None and (not resumable(job, runs) or replacing(job, rec[1], runs))
    if restart and math.isfinite(left := time_left(rec[1], job.start)):
        t, t0 = float(rec[1]["t"]), job.start or 0.0
        here = max(t0, reached_in(job.directory(runs)))  # a restart underway: from where it got
        return left * (job_t_end(job) - here) / (job_t_end(job) - t) / 3600.0
    if rec is not None and math.isfinite(left := time_left(rec[1], job.start)):
        return left / 3600.0
    nodes, steps = node_steps(job)
    if rec is not None and is_complete(rec[1]) and not restart:  # to extend from its final checkpoint
        steps *= 1.0 - float(rec[1].get("t_end") or 0.0) / job_t_end(job)
        return nodes * steps / rate / 3600.0
    setup = START_SECONDS_PER_NODE * nodes if job.start is None else 0.0
    return (nodes * steps / rate + setup) / 3600.0


def reached_in(directory: Path) -> float:
    """The time (tau) the run in ``directory`` reached: its running segment's last progress line
    (:data:`PROGRESS_LINE` in ``cli.log``) or its stopped segment's ``JOB.part/status.json``, the later; 0 where
    neither says."""
    t = 0.0
    try:
        t = float(json.loads((directory.with_name(directory.name + ".part") / "status.json").read_text())["t"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        lines = (directory / "cli.log").read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    for m in map(PROGRESS_LINE.match, reversed(lines)):
        if m:
            return max(t, float(m[2]))
    return t


def completed(directory: Path) -> bool:
    try:
        status = json.loads((directory / "status.json").read_text())
    except (OSError, ValueError):
        return False
    return status.get("run_status") == "completed" and (directory / "run.nc").is_file()


class Stop(StopOnSignals):
    """SIGTERM / SIGINT to this script while a job runs (:class:`torchfrac.interrupt.StopOnSignals`): passed on
    to every running job (each checkpoints and writes its file, or at a second signal stops at once), and no
    further job is started."""

    def __init__(self) -> None:
        super().__init__()
        self.procs: set[subprocess.Popen] = set()

    def _handle(self, signum, _frame) -> None:
        self.received = signum
        for proc in list(self.procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM if signum == signal.SIGTERM else signal.SIGINT)


MIN_FREE_GB = 5.0
"""Free space (GiB) in RUNS below which no job starts: a full-size job's checkpoints (26-74 MB, written beside the
old one) and its snapshots (7-33 MB each, uncompressed in the stream) need room, and a write that fails for lack
of it stops the run without its last checkpoint."""

SNAPSHOT_FILES = ("run.nc", "run.snapshots.partial.nc")
"""A run segment's files that hold its field snapshots: run.nc once it stopped, else the crash-safe stream."""


def keep_snapshots(segment: Path, store: Path) -> Path | None:
    """Move a run segment's snapshots (its run.nc, else its snapshot stream) into ``store`` as
    ``segmentNN.nc`` (NN counting up), before the segment's directory is removed: a resumed run carries its
    series on but not the earlier segments' snapshots. Returns the kept file (None: the segment had none)."""
    import netCDF4

    for name in SNAPSHOT_FILES:
        src = segment / name
        if not src.is_file():
            continue
        with _ARCHIVING:
            try:
                with netCDF4.Dataset(src) as nc:
                    n = len(nc.dimensions["snapshot_time"]) if "snapshot_time" in nc.dimensions else 0
            except OSError:
                n = 0
        if n:
            store.mkdir(parents=True, exist_ok=True)
            dst = store / f"segment{len(list(store.glob('segment*.nc'))):02d}.nc"
            shutil.move(src, dst)
            return dst
    return None


def keep_checkpoints(segment: Path, store: Path) -> list[Path]:
    """Move a run segment's kept checkpoints (``checkpoint-tT.pt``, :class:`torchfrac.callbacks.CheckpointKeeper`)
    into ``store`` before the segment's directory is removed (a later one of the same time replaces it)."""
    moved = []
    for src in sorted(segment.glob(KEPT_CHECKPOINTS)):
        store.mkdir(parents=True, exist_ok=True)
        moved.append(Path(shutil.move(src, store / src.name)))
    return moved


def keep_segment(segment: Path, job_dir: Path) -> None:
    """A run segment's snapshots and kept checkpoints into ``JOB.snapshots/`` and ``JOB.checkpoints/``."""
    keep_snapshots(segment, job_dir.with_name(job_dir.name + ".snapshots"))
    keep_checkpoints(segment, job_dir.with_name(job_dir.name + ".checkpoints"))


def run_job(job: Job, runs: Path, archive: Path, stop_at: float | None, stop: Stop | None = None,
            threads: int | None = None, archive_every: float = ARCHIVE_EVERY) -> str:
    """Run (or resume) one job, archiving its series every ``archive_every`` s, at its stop and at its end;
    returns what happened."""
    stop = stop or Stop()
    d = job.directory(runs)
    if _archive(job, runs, archive) == "complete":
        return "done before"
    if stop_at is not None and time.time() >= stop_at:
        return "not started (deadline)"
    if stop.received:
        return f"not started ({stop.name})"
    free = shutil.disk_usage(runs if runs.exists() else runs.parent).free / 2**30
    if free < MIN_FREE_GB:
        return f"not started (disk: {free:.1f} GB free in {runs}, a job needs {MIN_FREE_GB:g})"
    resume = None
    part = d.with_name(d.name + ".part")
    if (d / "checkpoint.pt").is_file():
        if part.exists():
            keep_segment(part, d)
            shutil.rmtree(part)
        d.rename(part)
        resume = part
    elif (part / "checkpoint.pt").is_file():  # a resume stopped before its first checkpoint: from JOB.part again
        resume = part
    elif job.start is not None:
        where = job.start_checkpoints(runs)
        resume = next((p for p in where if p.is_file()), None)
        if resume is None:
            return (f"not started (it starts from the base run's checkpoint at t = {job.start:g} tau, which is "
                    f"not here: {', '.join(shown(p) for p in where)})")
    if resume is None and job.start is None and job.archived:  # a restart from t = 0 over its partial archive
        keep_replaced(job, archive, runs)
    walls_before: dict[str, float] = {}
    saved_start = None
    if d.exists():
        keep_segment(d, d)
        if resume is None and (d / start_file.FILENAME).is_file():  # a fresh start stopped during its relaxation:
            saved_start = d.with_name(d.name + "." + start_file.FILENAME)  # it goes on, and so does its wall time
            (d / start_file.FILENAME).replace(saved_start)
            walls_before = walls(_manifest(d))
        shutil.rmtree(d)
    if resume == part:
        walls_before = walls(_manifest(part))
    began = _manifest(part).get("start") if resume == part else _rerun_note(job, resume, runs)
    cmd = command(job, runs, resume, threads)
    d.mkdir(parents=True, exist_ok=True)
    if saved_start is not None:  # the run goes on from it (torchfrac.start_file)
        saved_start.replace(d / start_file.FILENAME)
    print(f"[{datetime.now():%H:%M:%S}] {' '.join(cmd[1:])}", flush=True)
    t0, here = time.time(), machine()

    def note(rc: int | None) -> float:
        per = {**walls_before, here: walls_before.get(here, 0.0) + time.time() - t0}
        wall = sum(per.values())
        (d / "reproduce.json").write_text(json.dumps(
            {"command": "python " + " ".join(cmd[1:]), "wall_s": round(wall, 1), "machine": here,
             "walls": {m: round(w, 1) for m, w in per.items()},
             "exit_code": rc, ("finished" if rc is not None else "updated"): datetime.now(UTC).isoformat(
                 timespec="seconds"), **({"start": began} if began else {})}, indent=1))
        return wall

    with open(d / "reproduce.log", "w") as log:
        env = {**os.environ}
        env.setdefault(start_file.STORE_ENV, str(runs / START_STORE))
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, env=env)
        stop.procs.add(proc)
        note(None)  # the manifest from the start: an archive of this segment's stream before the first
        # archive_every would otherwise carry none (no command, no wall time)
        signalled = False
        while True:
            wait = archive_every if stop_at is None else min(archive_every, max(1.0, stop_at - time.time()))
            try:
                rc = proc.wait(timeout=wait)
                break
            except subprocess.TimeoutExpired:
                if stop_at is not None and time.time() >= stop_at:
                    # once: the run stops at the end of its output interval (5-20 s at full size) with its
                    # checkpoint and run.nc, and a second SIGTERM tells it to stop at once, without them
                    if not signalled:
                        proc.send_signal(signal.SIGTERM)
                        signalled = True
                    continue
                note(None)
                _archive(job, runs, archive)
        stop.procs.discard(proc)
    wall = note(rc)
    if completed(d) and part.exists():
        keep_segment(part, d)
    state = _archive(job, runs, archive)
    if not job.archived:
        agree = rerun_agreement(job, archive, runs) if state else "not complete"
        if state:  # for the manifest of the check that starts from it (_rerun_note)
            (d / RERUN_NOTE).write_text(json.dumps({"agreement": agree, "wall_s": round(wall, 1),
                                                    "machine": machine()}, indent=1))
        return f"exit {rc} after {wall:.0f} s (rerun {agree})"
    return f"exit {rc} after {wall:.0f} s (archive: {state or 'nothing'})"


NOT_PHYSICS = ("output.", "solver.", "resume", "hydra.")
"""Config keys that do not change what a run computes (where it writes, how the same step is evaluated)."""


def physics(job: Job) -> dict:
    """The job's resolved config (its preset under its and its variant's overrides), flat, without
    :data:`NOT_PHYSICS` keys: two jobs with equal ones compute the same run (to round-off)."""
    from omegaconf import OmegaConf

    from torchfrac.checkpoint import flatten

    cfg = OmegaConf.to_container(compose([f"experiment={job.preset}", *overrides(job)]), resolve=True)
    return {k: v for k, v in flatten(cfg).items() if not k.startswith(NOT_PHYSICS)}


def twins(jobs: Sequence[Job]) -> dict[Job, Job]:
    """Each job whose run an earlier one of ``jobs`` computes already (:func:`physics` equal, the same start),
    with that earlier job: fig4a's ell0/xi = 0.29 member is fig3a's G0/Gamma0 = 2.6 member (run 2)."""
    seen: list[tuple[dict, float | None, Job]] = []
    out: dict[Job, Job] = {}
    for job in jobs:
        key = physics(job)
        first = next((j for k, start, j in seen if k == key and start == job.start), None)
        if first is not None:
            out[job] = first
        else:
            seen.append((key, job.start, job))
    return out


def archive_twin(job: Job, twin: Job, archive: Path) -> str:
    """Archive, as ``job``'s, the run of ``twin`` (an earlier job of the same physics, :func:`twins`) instead
    of running it again: its series and manifest (``same_as`` naming it), where its archive reaches further
    than what ``job`` has. Returns what happened."""
    name = twin.directory(archive).relative_to(archive).as_posix()
    with _ARCHIVING:
        rec = record(twin, archive)
        if rec is None:
            return f"not started (the same run as {name}, which has not run yet)"
        src, info = rec
        dst = job.directory(archive)
        have = record(job, archive)
        if have is None or have[1].get("same_as") != name or src.stat().st_mtime > have[0].stat().st_mtime:
            dst.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / "series.nc")
            (dst / "reproduce.json").write_text(json.dumps({**info, "same_as": name}, indent=1))
    state = "complete" if reaches(job, info) else "partial"
    return f"the same run as {name}: its archive ({state}), not run again"


def run_jobs(todo: Sequence[Job], runs: Path, archive: Path, stop_at: float | None, stop: Stop,
             threads: int | None = None, archive_every: float = ARCHIVE_EVERY, slots: int = 1,
             refresh: Callable[[], Sequence[Job]] | None = None) -> None:
    """Run the jobs in their order, up to ``slots`` at once: each slot takes the next job as its last one ends;
    a job an earlier one computes already (:func:`twins`) takes that one's archive instead. With ``refresh``
    (the campaign: :func:`campaign_jobs` of the archive), a slot takes the next job of the list it returns then,
    less those taken: a check or a study that a job's end asks for (:func:`event_checks`, :func:`kink_checks`)
    runs in the same call, in its place in the order. Two one-thread jobs side by side did about 1.5x the work of
    one two-thread job on the 2-core Zen 5 VM and ~1.05x on the Zen 3 one (docs/performance.md)."""
    same = twins(todo)
    queue, take, taken = [j for j in todo if j not in same], threading.Lock(), set()
    for job, twin in same.items():
        print(f"{job.directory(runs).relative_to(runs)}: {archive_twin(job, twin, archive)}", flush=True)

    def next_job() -> Job | None:
        with take:
            if refresh is not None:
                with _ARCHIVING:  # it reads the archive (HDF5 is not thread-safe)
                    queue[:] = [j for j in refresh() if j not in same and j.directory(runs) not in taken]
            # a check waits while its base run's rerun to its start runs (on_this_machine)
            job = next((j for j in queue if not (j.start is not None and not resumable(j, runs)
                                                 and rerun_to_start(j).directory(runs) in taken)), None)
            if job is None:
                return None
            queue.remove(job)
            taken.add(job.directory(runs))
            return job

    def slot() -> None:
        while not stop.received:
            job = next_job()
            if job is None:
                return
            what = run_job(job, runs, archive, stop_at, stop, threads, archive_every)
            print(f"{job.directory(runs).relative_to(runs)}: {what}", flush=True)

    workers = [threading.Thread(target=slot, name=f"slot{i}", daemon=True) for i in range(max(1, slots))]
    for w in workers:
        w.start()
    while any(w.is_alive() for w in workers):  # the main thread stays free for the signal handler
        for w in workers:
            w.join(timeout=1.0)
    for job, twin in same.items():  # a twin that ran on here
        archive_twin(job, twin, archive)


def lock_runs(runs: Path, wait: float = 2.0):
    """An exclusive lock on RUNS/.reproduce.lock (held while the returned file is open); exits where another
    reproduce.py still holds it after ``wait`` seconds (a :func:`running_by` of ``--status`` holds a shared lock
    for an instant, which must not keep a campaign from starting)."""
    runs.mkdir(parents=True, exist_ok=True)
    f = open(runs / ".reproduce.lock", "a+")  # noqa: SIM115 - held open for the lock's lifetime
    give_up = time.monotonic() + wait
    while True:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() >= give_up:
                f.seek(0)
                holder = f.read().strip() or "pid ?"
                f.close()
                raise SystemExit(f"reproduce: another reproduce.py runs jobs in {runs} ({holder}); "
                                 "one at a time") from None
            time.sleep(0.05)
    f.truncate(0)
    f.write(f"pid {os.getpid()}, started {datetime.now(UTC):%Y-%m-%d %H:%M} UTC\n")
    f.flush()
    return f


PROGRESS_LINE = re.compile(r"^\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)[,.]\d+\].* t = ([\d.]+) / ([\d.]+) tau")
"""A run's progress line in its cli.log (torchfrac.progress): the log's local time stamp, t and t_end (tau)."""

INIT_LINE = re.compile(r"^\[\d{4}-\d\d-\d\d (\d\d:\d\d:\d\d)[,.]\d+\]\[torchfrac\]\[INFO\] - init: (.*)$")
"""A line of the start's set-up in a run's cli.log (torchfrac.build, torchfrac.start_file: its relaxation's
progress and saves): the log's local time and the text."""


def running_by(runs: Path) -> str | None:
    """What the lock file says of the reproduce.py that holds RUNS's lock (pid, start), None where none holds it."""
    lock = runs / ".reproduce.lock"
    if not lock.is_file():
        return None
    with open(lock, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            return f.read().strip() or "pid ?"
        fcntl.flock(f, fcntl.LOCK_UN)
    return None


def live(runs: Path, window: int = 30, now: datetime | None = None) -> list[str]:
    """One line per job in RUNS whose segment has not ended (its reproduce.json without an exit code): how far it
    is (t of t_end tau, from its cli.log's last progress line), its seconds per tau over the last ``window``
    progress lines and the hours left at that pace; a job whose last line is over 15 minutes old (or whose
    campaign holds no lock) is marked stopped. A job still setting up gives its last ``init:`` line (its start's
    relaxation: how far, how long)."""
    now = now or datetime.now()
    holder = running_by(runs)
    out = [f"campaign: {'running, ' + holder if holder else 'not running (no reproduce.py holds RUNS)'}"]
    for manifest in sorted(runs.glob("*/*/*/reproduce.json")):
        info = _manifest(manifest.parent)
        if info.get("exit_code") is not None or manifest.parent.name.endswith(".part"):  # ended, or an earlier
            continue  # segment (JOB.part, resumed from)
        name = manifest.parent.relative_to(runs).as_posix()
        try:
            text = (manifest.parent / "cli.log").read_text(errors="replace")
        except OSError:
            text = ""
        points = [(datetime.strptime(m[1], "%Y-%m-%d %H:%M:%S"), float(m[2]), float(m[3]))
                  for m in map(PROGRESS_LINE.match, text.splitlines()) if m][-window:]
        if not points:
            init = [m for m in map(INIT_LINE.match, text.splitlines()) if m]
            out.append(f"{name}: setting up" + (f", at {init[-1][1]}: {init[-1][2]}" if init
                                                else " (no progress line yet)"))
            continue
        (t0_wall, t0, _), (t1_wall, t1, t_end) = points[0], points[-1]
        line = f"{name}: t = {t1:g} of {t_end:g} tau at {t1_wall:%H:%M:%S}"
        pace = (t1_wall - t0_wall).total_seconds() / (t1 - t0) if t1 > t0 else math.nan
        if math.isfinite(pace):
            line += (f", {pace:.2f} s/tau over the last {t1 - t0:g} tau, ~{(t_end - t1) * pace / 3600:.1f} h left "
                     f"at that pace")
        if holder is None or (now - t1_wall).total_seconds() > 900:
            line += " (stopped: no progress line since then)" if holder else " (stopped)"
        out.append(line)
    return out


def _manifest(directory: Path) -> dict:
    """The job's reproduce.json; for a run made otherwise (no such file), the wall time of its status.json."""
    for name in ("reproduce.json", "status.json"):
        try:
            info = json.loads((directory / name).read_text())
        except (OSError, ValueError):
            continue
        return info if name == "reproduce.json" else {"wall_s": info.get("wall_s")}
    return {}


def shown(path: Path) -> str:
    """The path relative to the repository where it lies inside it."""
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)
