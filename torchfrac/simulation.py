"""Simulation: the clock, the run loop and its stop criteria, over the parts :mod:`torchfrac.build` makes.

:func:`torchfrac.build.build` turns the config into the grid, loads, dt limits and model, and
:func:`torchfrac.build.start` into the state at t = 0 (or a checkpoint resumes). The loop steps on tensors only, in
blocks: between blocks the block callbacks act (the load ramp, the treadmill's sponges), and every
``output.interval`` the sampler (:mod:`torchfrac.callbacks.sampler`: probe, watchdog, recorder) takes a sample,
after which each callback whose schedule is due acts (the treadmill's shift, snapshots, streams, the
checkpointer; :mod:`torchfrac.callbacks`). Each part owns its piece of the checkpoint, which is assembled from
them. The properties below keep the simulation's older attributes (status, window offsets, the ramp's strains).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import operator
import time as _time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from torchfrac.build import build, estimate_sizes, member_coords, run_attrs, start
from torchfrac.callbacks import (
    RAMP_BLOCK,
    SPONGE_BLOCK,
    Callback,
    Checkpointer,
    CheckpointKeeper,
    LoadRamp,
    Snapshots,
    Sponge,
    Streams,
    TreadmillWindow,
    Watchdog,
)
from torchfrac.callbacks.sampler import Sampler, sampled_names
from torchfrac.checkpoint import check_resume, load_checkpoint, rng_state, set_rng_state
from torchfrac.config import Resolved, resolve, snapshot_schedule, to_config
from torchfrac.diagnostics import energies
from torchfrac.diagnostics.tip import tip_position
from torchfrac.errors import ConfigError
from torchfrac.geometry.perturb import kink
from torchfrac.interrupt import StopOnSignals
from torchfrac.kernels.fast import make_advance
from torchfrac.progress import Progress, StealMeter
from torchfrac.recording import DIVERGED, REACHED_END, RUNNING, STATUS_NAMES, TIP_SPLIT, Recorder, run_record
from torchfrac.state import STATE_FIELDS, State

__all__ = ["DIVERGED", "RAMP_BLOCK", "REACHED_END", "RUNNING", "SPONGE_BLOCK", "STATE_FIELDS", "STATUS_NAMES",
           "TIP_SPLIT", "Simulation", "estimate_sizes", "save", "simulate"]

log = logging.getLogger("torchfrac")


def _view(path: str, doc: str) -> property:
    """A read-only property: the attribute at the dotted ``path`` of the simulation (one of its parts')."""
    return property(operator.attrgetter(path), doc=doc)


class Simulation:
    """A batch of strips advanced together.

    ``sim.state`` (a :class:`State`), ``sim.model``, ``sim.t`` (tau) and
    ``sim.step`` give step-level access; ``sim.advance(n)`` steps, ``sim.run()``
    runs to a stop condition and returns the dataset. ``sim.geometry`` is the
    strip, treadmill or centred-crack geometry; in a treadmill ``sim.window_offset``
    (xi, per member) maps window x to material x.
    """

    def __init__(self, resolved: Resolved):
        # when the work not yet in a checkpoint began (time.monotonic): the build, a start's relaxation included,
        # then each checkpoint; the wall-clock checkpoint cadence (WallTimeInterval) counts from it
        self.unsaved_since = _time.monotonic()
        self.resolved = resolved
        built = build(resolved)
        # the build's parts as attributes (cfg, members, device, dtype, geometry, grid, eps, ec, beta, dt, limits,
        # wake_limit, J_half_length, J_half_height, sizes, model, tip_x0)
        vars(self).update({f.name: getattr(built, f.name) for f in dataclasses.fields(built)})
        cfg, dg = self.cfg, self.cfg.diagnostics
        self.t = 0.0
        self.step = 0
        self.run_start_step = 0
        # t = t_base + (step - step_base) dt; (0, 0) unless resumed with a different time.dt
        self._t_base, self._step_base = 0.0, 0
        B = len(self.members)
        self.watchdog = Watchdog(B, dg.energy_warn, dg.energy_diverged)
        self.sampler = Sampler(Recorder(B, self.grid.dx, cfg.time.arrest_time, split_samples=dg.split_samples),
                               self.watchdog, cfg.output.interval)
        # the callbacks, in the order they act: between step blocks, then after each sample (torchfrac.callbacks)
        self.ramp = LoadRamp(self.eps, cfg.init.ramp_time)
        self.window = TreadmillWindow(B)
        self.sponge = Sponge(self.window)
        out = cfg.output
        self.block_callbacks: list[Callback] = [self.ramp, self.sponge]
        self.snapshots = Snapshots(snapshot_schedule(out.snapshot_times, out.snapshot_interval, cfg.time.t_end))
        self.streams = Streams(out.path)
        self.checkpointer = Checkpointer(out.checkpoint_interval, out.checkpoint_wall_interval, out.path)
        self.keeper = CheckpointKeeper(out.checkpoint_keep_interval, out.path)
        self.callbacks: list[Callback] = [self.window, self.snapshots, self.streams, self.checkpointer,
                                          self.keeper]
        self.run_status = "not started"
        self.wall_time = 0.0
        self.cpu_steal: float | None = None  # the hypervisor's share of the CPU time during run() (progress.StealMeter)
        self.resumed_from: str | None = None
        self.relax_info = {"iterations": 0, "residual": float("nan")}
        if cfg.resume:
            self._resume(load_checkpoint(cfg.resume))
        else:
            begin = start(built)
            self.state, self.relax_info = begin.state, begin.relax_info
            self.ramp.start_at(begin.eps_start)
            self.ramp.eps_applied = begin.eps_applied

    @classmethod
    def from_config(cls, cfg: Any) -> Simulation:
        """Validate ``cfg`` (DictConfig or dict) and build the simulation."""
        return cls(resolve(cfg))

    # views of the parts (read-only; the attributes the simulation had before its parts were callbacks) ------
    recorder = _view("sampler.recorder", "The sampled series and member status "
                                         "(:class:`~torchfrac.recording.Recorder`).")
    probed = _view("sampler.probed", "The last sample's probe values (window frame).")
    status = _view("sampler.recorder.status", "Status code per member (int8; "
                                              ":data:`~torchfrac.recording.STATUS_NAMES`).")
    diverged_time = _view("sampler.recorder.diverged_time", "Time (tau) each member diverged, NaN if it has not.")
    window_columns = _view("window.columns", "Treadmill: columns each member's window has shifted (int64; zero in a "
                                             "fixed strip).")
    treadmill_energy = _view("window.energy", "Treadmill: energy (e_c xi^2) the shifts brought in less what the "
                                              "sponges absorbed, per member.")
    eps_start = _view("ramp.eps_start", "The background strain the load ramp starts from, per member.")
    eps_applied = _view("ramp.eps_applied", "The background strain applied now, per member.")
    ramp_work = _view("ramp.ramp_work", "The work of the load ramp's stretches so far (e_c xi^2), per member.")
    checkpoint_file = _view("checkpointer.path", "Where periodic checkpoints go: beside ``output.path`` (None "
                                                 "without an output path).")
    checkpoints = _view("checkpointer.written", "Each checkpoint written: its time (tau), seconds and bytes.")

    @property
    def window_offset(self) -> np.ndarray:
        """Treadmill window offset per member (xi): x_material = x_window + window_offset."""
        return self.window_columns * self.grid.dx

    # the load ramp (torchfrac.callbacks.ramp) ------------------------------------------------
    def ramp_strain(self, t: float) -> np.ndarray:
        """Background strain applied at time t (tau): from the preload's to the load's over ``init.ramp_time``
        (:meth:`LoadRamp.strain <torchfrac.callbacks.ramp.LoadRamp.strain>`)."""
        return self.ramp.strain(t)

    def ramping(self) -> bool:
        """Whether the load ramp still has strain to apply."""
        return self.ramp.active(self)

    # stepping -----------------------------------------------------------------------
    def build_step(self) -> None:
        """Build the step's fast path now (the fused CPU kernel once per machine, loaded otherwise), so that a
        timing that follows counts steps only; :meth:`run` does this before it starts its clock."""
        self._stepper()

    def _stepper(self):
        """The ``advance(state, n)`` of the solver.* path for the current model, built on first use.

        Building it may build the fused CPU kernel (once per machine); :meth:`run`
        calls this before it starts its clock, so that time is not counted as
        stepping. (torch.compile's compile happens in the first call instead.)
        """
        if getattr(self, "_advance", (None,))[0] is not self.model:
            n_run = math.ceil(self.cfg.time.t_end / self.dt)
            solver = self.cfg.solver
            self._advance = (self.model, make_advance(self.model, self.dt, solver.compile, n_steps=n_run,
                                                      cpu_kernel=solver.cpu_kernel,
                                                      cuda_kernel=solver.cuda_kernel))
            log.info("step: %s (solver.compile=%s, solver.cpu_kernel=%s, solver.cuda_kernel=%s)",
                     self._advance[1].path, solver.compile, solver.cpu_kernel, solver.cuda_kernel)
        return self._advance[1]

    def advance(self, n_steps: int) -> State:
        """Advance every member by ``n_steps`` steps of ``time.dt``."""
        self.state = self._stepper()(self.state, int(n_steps))
        self.step += int(n_steps)
        self.t = self._t_base + (self.step - self._step_base) * self.dt
        return self.state

    def energies(self) -> dict[str, np.ndarray]:
        """Per-member energies (e_c xi^2) of the current state."""
        return {k: v.detach().double().cpu().numpy() for k, v in energies(self.model, self.state).items()}

    def tip(self) -> tuple[np.ndarray, np.ndarray]:
        """Current sub-grid crack tip (tip_x, tip_y) in xi, per member (material frame)."""
        tx, ty = tip_position(self.state.phi, self.grid.dx, -0.5 * self.grid.H)
        return tx.double().cpu().numpy() + self.window_offset, ty.double().cpu().numpy()

    # diagnostics --------------------------------------------------------------------
    def _sample(self) -> None:
        """Take a sample now (:class:`~torchfrac.callbacks.sampler.Sampler`)."""
        self.sampler(self)

    def _shift(self, win_x: np.ndarray, e_before: np.ndarray) -> None:
        """Treadmill: shift every member whose tip passed the window point (:class:`TreadmillWindow
        <torchfrac.callbacks.treadmill.TreadmillWindow>`, which runs it after every sample)."""
        self.window.shift(self, win_x, e_before)

    def _absorb(self, n_steps: int) -> None:
        """Treadmill: damp the momentum in the absorbing end layers over ``n_steps`` steps (:class:`Sponge
        <torchfrac.callbacks.treadmill.Sponge>`, which runs it between step blocks)."""
        self.sponge(self, n_steps)

    def done(self) -> bool:
        """True when every member has reached the end (split or not) or diverged (arrested members may restart)."""
        st = self.recorder.status
        return bool(np.all((st == REACHED_END) | (st == DIVERGED) | ((st == TIP_SPLIT) & self.recorder.ended)))

    # checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The simulation's own piece of a checkpoint: its config, clock, State, RNG and start."""
        return {"config_yaml": OmegaConf.to_yaml(self.cfg, resolve=True), "step": int(self.step), "t": float(self.t),
                "state": {k: getattr(self.state, k).detach().cpu() for k in STATE_FIELDS}, "rng": rng_state(),
                "relax_iterations": int(self.relax_info["iterations"])}

    @property
    def parts(self) -> list[Callback]:
        """The sampler and the callbacks: what owns a piece of the checkpoint besides the simulation itself."""
        return [self.sampler, *self.block_callbacks, *self.callbacks]

    def checkpoint_payload(self) -> dict[str, Any]:
        """The checkpoint assembled from the parts' state_dicts (:meth:`Checkpointer.payload
        <torchfrac.callbacks.writers.Checkpointer.payload>`)."""
        return self.checkpointer.payload(self)

    def save_checkpoint(self, path: str | Path | None = None) -> Path:
        """Write a checkpoint (default: ``checkpoint.pt`` beside ``output.path``) atomically; return its path."""
        out = self.checkpointer.save(self, path)
        self.unsaved_since = _time.monotonic()
        return out

    def _resume(self, ck: dict[str, Any]) -> None:
        check_resume(ck, self.cfg)
        self.load_state_dict(ck)
        for part in self.parts:
            part.load_state_dict(ck)
        self.resumed_from = ck["path"]
        log.info("resumed from %s at t = %.6g tau (step %d)", ck["path"], self.t, self.step)
        self._kick(ck)

    def _kick(self, ck: dict[str, Any]) -> None:
        """``kick.*`` (:class:`torchfrac.config.KickConfig`): move the fields around each tip sideways by
        ``kick.offset`` xi where the checkpoint is at ``kick.at`` tau and of a run not kicked so (a kicked run's
        own checkpoints carry its kick in their config and resume as they are)."""
        k = self.cfg.kick
        if not k.offset:
            return
        old = OmegaConf.create(ck["config_yaml"])
        if (OmegaConf.select(old, "kick.offset", default=0.0) == k.offset
                and OmegaConf.select(old, "kick.at", default=None) == k.at):
            return
        if abs(self.t - float(k.at)) > 0.5 * self.dt:
            raise ConfigError(f"kick.at={k.at:g} tau, but resume={self.cfg.resume!r} is a checkpoint at t = "
                              f"{self.t:g} tau (of a run not kicked): give the checkpoint the kick starts from")
        tx, ty = tip_position(self.state.phi, self.grid.dx, -0.5 * self.grid.H)
        self.state = kink(self.model, self.state, self.grid, tx, float(k.offset), float(k.behind), float(k.ahead))
        _, ty_after = tip_position(self.state.phi, self.grid.dx, -0.5 * self.grid.H)
        log.info("kicked the path %g xi sideways at t = %.6g tau: tip_y %s -> %s xi", k.offset, self.t,
                 np.round(ty.cpu().numpy(), 3).tolist(), np.round(ty_after.cpu().numpy(), 3).tolist())

    def load_state_dict(self, ck: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`, from a loaded checkpoint."""
        st = ck["state"]
        self.state = State(**{k: st[k].to(device=self.device, dtype=self.dtype) for k in STATE_FIELDS})
        self.step = int(ck["step"])
        self.t = float(ck["t"])
        if self.step * self.dt != self.t:  # time.dt changed on resume: count time from the checkpoint
            self._t_base, self._step_base = self.t, self.step
        set_rng_state(ck["rng"])
        self.relax_info = {"iterations": int(ck.get("relax_iterations", 0)), "residual": float("nan")}

    # the loop -------------------------------------------------------------------------
    def run(self, progress: bool | None = None, t_end: float | None = None):
        """Run to ``time.t_end`` or until every member has reached the end or diverged; return the Dataset.

        ``t_end`` (tau) stops at the first sample at or after it instead (at most ``time.t_end``); a later
        ``run()`` continues from there. A run in segments steps, samples and snapshots exactly as one run
        (the final snapshot only at ``time.t_end``), and each Dataset returned holds every sample so far.

        With ``output.path`` set, the time series and snapshots stream to ``*.partial.nc`` files as the run
        goes, checkpoints are written every ``output.checkpoint_interval`` tau, at the first sample after each
        ``output.checkpoint_wall_interval`` seconds of wall time since the last one, and at the end, and the
        complete NetCDF (and PNG) is written at the end, also when the run fails or is interrupted by
        SIGINT/SIGTERM (``run_status`` says which).
        """
        cfg = self.cfg
        rec = self.recorder
        steps_per_out = self.sampler.schedule.steps(self.dt)
        n_total = self._step_base + math.ceil((cfg.time.t_end - self._t_base) / self.dt - 1e-9)
        if t_end is not None:  # a segment ends on the sample grid, so the next run() keeps it
            samples = max(1, math.ceil((t_end - self.t) / cfg.output.interval - 1e-9))
            n_total = min(n_total, self.step + samples * steps_per_out)
        stop_t = self._t_base + (n_total - self._step_base) * self.dt
        for cb in (*self.block_callbacks, *self.callbacks):
            cb.initialize(self)
        blocks = [(cb, cb.schedule.steps(self.dt)) for cb in self.block_callbacks]
        show = cfg.output.progress if progress is None else progress
        self._stepper()  # before the clock: may build the fused CPU kernel (once per machine)
        bar = Progress(cfg.time.t_end, enabled=show, members=len(self.members), t0=self.t)
        wall0, steal = _time.perf_counter(), StealMeter()
        self.run_start_step = self.step  # steps before this call (a resumed run's checkpoint) are not timed
        self.run_status = "running"
        try:
            with StopOnSignals() as stop:
                if not rec.series.time:
                    self._sample()
                    self._after_sample()
                while self.step < n_total and not self.done() and stop.received is None:
                    n = min(steps_per_out, n_total - self.step)
                    acting = [cb for cb, _ in blocks if cb.active(self)]  # asked once per output interval
                    block = min([n, *(k for cb, k in blocks if cb in acting)])
                    done = 0
                    while done < n:
                        k = min(block, n - done)
                        self.advance(k)
                        done += k
                        for cb in acting:
                            cb(self, k)
                    self._sample()
                    self._after_sample()
                    bar.update(self.t, rec.series.rows["tip_x"][-1], rec.speeds(self.beta))
            bar.close()
            whole = stop_t >= cfg.time.t_end - 1e-9 or self.done()  # not a segment of a run
            self.run_status = (f"interrupted by {stop.name}" if stop.received is not None
                               else "completed" if whole else f"segment to t = {stop_t:g} tau")
            for cb in self.callbacks:  # the final snapshot of a complete run, the last checkpoint
                cb.finalize(self, whole and stop.received is None)
        except BaseException as e:
            bar.close()
            self.run_status = f"failed: {type(e).__name__}: {e}"
            self.wall_time, self.cpu_steal = _time.perf_counter() - wall0, steal.fraction()
            try:
                self._finish()
            except Exception as e2:  # noqa: BLE001 - the original error is re-raised below
                log.error("could not write the output of the failed run: %s", e2)
            raise
        self.wall_time, self.cpu_steal = _time.perf_counter() - wall0, steal.fraction()
        return self._finish()

    def _after_sample(self) -> None:
        """Each callback whose schedule is due acts, in order (the treadmill's shift, snapshots, checkpoints)."""
        for cb in self.callbacks:
            if cb.active(self) and cb.schedule.due(self):
                cb(self)
                cb.schedule.fired(self)

    def _sampled_names(self) -> tuple[str, ...]:
        return sampled_names(self.geometry.two_tips)

    def _finish(self):
        """Build the Dataset; with an output path write the complete file (and PNG), then drop the streams."""
        ds = self.dataset()
        if self.cfg.output.path:
            save(ds, self.cfg.output.path, self.cfg.output.plot)
        self.streams.close(remove=bool(self.cfg.output.path))
        return ds

    def member_coords(self) -> dict[str, np.ndarray]:
        """The member coordinates of the run's files (:func:`torchfrac.build.member_coords`)."""
        return member_coords(self)

    def run_attrs(self) -> dict[str, object]:
        """The run's global attributes apart from its status (:func:`torchfrac.build.run_attrs`)."""
        return run_attrs(self, self.relax_info, self.resumed_from)

    def dataset(self):
        """The run so far as an xarray Dataset (schema: docs/output.md), with its oscillations and regime
        (:func:`torchfrac.analysis.analyse_run`)."""
        from torchfrac.analysis import analyse_run
        from torchfrac.output import build_dataset

        x, y = self.grid.coords()
        attrs = {**self.run_attrs(), "run_status": self.run_status, "steps": int(self.step)}
        rec = run_record(self.recorder, self.beta, self.snapshots.frames, x.numpy(), y.numpy(), self.member_coords(),
                         attrs, OmegaConf.to_yaml(self.cfg, resolve=True))
        return analyse_run(build_dataset(rec), split_samples=int(self.cfg.diagnostics.split_samples))


def save(ds, path: str | Path, plot: bool = True) -> Path:
    """Write the run's NetCDF to ``path`` and, if ``plot``, its PNG beside it; return the NetCDF path."""
    from torchfrac.output import plot_run, write_netcdf

    out = write_netcdf(ds, path)
    log.info("wrote %s", out)
    if plot:
        log.info("wrote %s", plot_run(ds, Path(out).with_suffix(".png")))
    return out


def simulate(cfg: Any, path: str | Path | None = None):
    """Run a config to the end and return its Dataset; with a path (or ``output.path``) the run streams,
    checkpoints and writes its NetCDF (and PNG) there."""
    cfg = to_config(cfg)
    if path is not None:
        cfg.output.path = str(path)
    return Simulation.from_config(cfg).run()
