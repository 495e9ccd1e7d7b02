"""Simulation: builds model and state from a config, runs the loop, records diagnostics.

The step loop runs on tensors only; the host reads the state (tip, energies,
finiteness) once per output interval.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf

from torchfrac import diagnostics
from torchfrac.checkpoint import FILENAME as CHECKPOINT_FILENAME
from torchfrac.checkpoint import config_diff, flatten, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from torchfrac.config import ConfigError, Member, Resolved, resolve, to_config
from torchfrac.fast import make_advance
from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, seed_crack_phi, stretched_u
from torchfrac.grid import cell_avg_T
from torchfrac.interrupt import StopOnSignals
from torchfrac.model import Model, make_model, strain_energy
from torchfrac.relax import relax
from torchfrac.stability import check_dt, dt_limits
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import init_fn

log = logging.getLogger("torchfrac")

RUNNING, ARRESTED, REACHED_END, DIVERGED = 0, 1, 2, 3
STATUS_NAMES = ("running", "arrested", "reached_end", "diverged")
# Peak working sets per member and node, in fields of the run's dtype (stepping, eager) and in float64 fields
# (the static relaxation), measured with ru_maxrss on a 165k-node, 2-member strip (docs/numerics.md).
STEP_FIELDS = 130
RELAX_FIELDS = 190


def pick_device(name: str) -> torch.device:
    """``auto`` picks CUDA when present; ``cuda`` without a GPU is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device='cuda' but no CUDA device is available; use device=auto or device=cpu")
    return torch.device(name)


@dataclass
class _Series:
    """Host-side time series collected at output intervals."""

    time: list[float] = field(default_factory=list)
    rows: dict[str, list[np.ndarray]] = field(default_factory=dict)
    status: list[np.ndarray] = field(default_factory=list)

    def add(self, t: float, values: dict[str, np.ndarray], status: np.ndarray) -> None:
        self.time.append(t)
        for k, v in values.items():
            self.rows.setdefault(k, []).append(v)
        self.status.append(status.copy())


class Simulation:
    """A batch of strips advanced together.

    ``sim.state`` (a :class:`State`), ``sim.model``, ``sim.t`` (tau) and
    ``sim.step`` give step-level access; ``sim.advance(n)`` steps, ``sim.run()``
    runs to a stop condition and returns the dataset.
    """

    def __init__(self, resolved: Resolved):
        self.resolved = resolved
        cfg = resolved.cfg
        self.cfg = cfg
        self.members: tuple[Member, ...] = resolved.members
        self.device = pick_device(cfg.device)
        self.dtype = torch.float32 if cfg.dtype == "float32" else torch.float64
        g, m = cfg.geometry, cfg.material
        self.grid = grid_from_lengths(g.H, g.W, cfg.grid.dx)
        if (self.grid.ny - 1) % 2 == 0:
            log.warning("geometry.H=%g is an even number of cells (%d): the crack line is a node row; an odd number "
                        "of cells (e.g. geometry.H=%g) puts it between rows (recommended, docs/numerics.md)",
                        g.H, self.grid.ny - 1, (self.grid.ny) * self.grid.dx)
        self.eps = np.array([
            background_strain(mb.G0_over_Gamma0, mb.ell0_over_xi, self.grid.H, m.elasticity, m.J_min) for mb in self.members
        ])
        self.ec = np.array([ec_over_mu(mb.ell0_over_xi) for mb in self.members])
        self.beta = np.array([mb.beta for mb in self.members])
        self.dt = float(cfg.time.dt)
        self.limits = dt_limits(self.grid.dx, self.beta, self.eps, m.elasticity, m.mass, m.J_min, m.J_guard)
        if cfg.time.check_dt:
            check_dt(self.dt, self.limits)
        elif any(self.dt > v for v in self.limits.values()):
            log.warning("time.dt=%g tau is above a stability limit (%s) and time.check_dt=false: members may diverge",
                        self.dt, ", ".join(f"{k} {v:.4g}" for k, v in self.limits.items()))
        _check_output_path(cfg.output.path)
        self.sizes = estimate_sizes(self)
        limit = cfg.output.max_bytes
        if limit is not None and self.sizes["output_bytes"] > limit:
            raise ConfigError(
                f"output.max_bytes={limit:.4g}: this run would write about {self.sizes['output_bytes']:.4g} bytes "
                f"({_describe_sizes(self.sizes)}); fewer output.snapshot_times, a smaller grid or a larger "
                f"output.max_bytes (null: no limit) are the ways out")
        log.info("estimated sizes: %s", _describe_sizes(self.sizes))
        self.model = self._model(self.dtype)
        self.tip_x0 = g.crack_tip * self.grid.W
        self.t = 0.0
        self.step = 0
        # t = t_base + (step - step_base) dt; (0, 0) unless resumed with a different time.dt
        self._t_base, self._step_base = 0.0, 0
        B = len(self.members)
        self.status = np.full(B, RUNNING, dtype=np.int8)
        self.diverged_time = np.full(B, np.nan)
        self.series = _Series()
        self.snapshots: list[tuple[float, dict[str, np.ndarray]]] = []
        self._d = np.zeros(B)
        self._last_tip: tuple[np.ndarray, np.ndarray] | None = None
        self._last_move_t = np.zeros(B)
        self._last_move_x: np.ndarray | None = None
        self.run_status = "not started"
        self._streams = None
        self.checkpoints: list[dict[str, float]] = []
        self.resumed_from: str | None = None
        self.relax_info = {"iterations": 0, "residual": float("nan")}
        if cfg.resume:
            self._resume(load_checkpoint(cfg.resume))
        else:
            self.state = self._initial_state()

    @classmethod
    def from_config(cls, cfg: Any) -> Simulation:
        """Validate ``cfg`` (DictConfig or dict) and build the simulation."""
        return cls(resolve(cfg))

    # construction -----------------------------------------------------------------
    def _model(self, dtype: torch.dtype) -> Model:
        m = self.cfg.material
        return make_model(self.grid, self.ec, self.beta, elasticity=m.elasticity, mass=m.mass, j_min=m.J_min, j_guard=m.J_guard,
                          residual=m.residual, void_quench=m.void_quench,
                          phi_keep=self.cfg.time.phi_keep, free=free_mask(self.grid, dtype, self.device), dtype=dtype,
                          stencil=self.cfg.grid.stencil,
                          device=self.device)

    def _initial_state(self) -> State:
        B = len(self.members)
        phi0 = torch.from_numpy(seed_crack_phi(self.grid, self.tip_x0)).to(torch.float64)
        phi = phi0.expand(B, 1, -1, -1).clone()
        amp = float(self.cfg.noise.amplitude)
        if amp > 0:
            for b, mb in enumerate(self.members):
                gen = torch.Generator().manual_seed(int(mb.seed))
                r = torch.rand(self.grid.ny, self.grid.nx, generator=gen, dtype=torch.float64)
                phi[b, 0] = phi[b, 0] * (1.0 - amp * r)
        phi = phi.to(self.device)
        u = stretched_u(self.grid, torch.tensor(self.eps, dtype=torch.float64, device=self.device))
        if self.cfg.init.relax:
            m64 = self._model(torch.float64)
            u, self.relax_info = relax(m64, u, phi, tol=self.cfg.init.relax_tol, max_iter=self.cfg.init.relax_max_iter)
            if not self.relax_info["residual"] <= self.cfg.init.relax_tol:
                log.warning("init.relax stopped after %d iterations at relative residual %.3g > init.relax_tol=%g: "
                            "the run starts from a state that is not in equilibrium (raise init.relax_max_iter)",
                            self.relax_info["iterations"], self.relax_info["residual"], self.cfg.init.relax_tol)
        u = u.to(self.dtype)
        phi = phi.to(self.dtype)
        return init_fn(self.model, u, torch.zeros_like(u), phi)

    # stepping -----------------------------------------------------------------------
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
        return {k: v.detach().double().cpu().numpy() for k, v in diagnostics.energies(self.model, self.state).items()}

    def tip(self) -> tuple[np.ndarray, np.ndarray]:
        """Current sub-grid crack tip (tip_x, tip_y) in xi, per member."""
        _, y = self.grid.coords()
        tx, ty = diagnostics.tip_position(self.state.phi, self.grid.dx, float(y[0]))
        return tx.double().cpu().numpy(), ty.double().cpu().numpy()

    # diagnostics --------------------------------------------------------------------
    def _sample(self) -> None:
        finite = diagnostics.finite_members(self.state).cpu().numpy()
        newly = (~finite) & (self.status != DIVERGED)
        if newly.any():
            self.status[newly] = DIVERGED
            self.diverged_time[newly] = self.t
            for b in np.flatnonzero(newly):
                log.warning("member %d diverged at t = %.4g tau (non-finite fields): frozen, its last good sample "
                            "is kept", b, self.t)
            self._freeze(newly)
        tx, ty = self.tip()
        en = self.energies()
        if self._last_tip is not None:
            px, py = self._last_tip
            step = np.hypot(tx - px, ty - py)
            self._d = self._d + np.where(np.isfinite(step), step, 0.0)
        dead = self.status == DIVERGED
        vals = {"tip_x": tx, "tip_y": ty, "d": self._d.copy(), **en}
        vals = {k: np.where(dead, np.nan, v) for k, v in vals.items()}
        self._update_status(tx)
        self._last_tip = (tx, ty)
        self.series.add(self.t, vals, self.status)
        if self._streams is not None:
            self._streams.sample(self.t, vals, self.status)

    def _freeze(self, members: np.ndarray) -> None:
        """Put diverged members at rest (u = 0, p = 0, phi = 1: an exact fixed point of the step)."""
        s = self.state
        keep = torch.from_numpy(~members).to(self.device)
        k4 = keep.view(-1, 1, 1, 1)
        zero = torch.zeros((), dtype=self.dtype, device=self.device)
        self.state = State(u=torch.where(k4, s.u, zero), p=torch.where(k4, s.p, zero),
                           phi=torch.where(k4, s.phi, torch.ones((), dtype=self.dtype, device=self.device)),
                           force=torch.where(k4, s.force, zero), rate=torch.where(k4, s.rate, zero),
                           strain=torch.where(k4, s.strain, zero), dissipated=torch.where(keep, s.dissipated, zero))

    def _update_status(self, tx: np.ndarray) -> None:
        live = self.status != DIVERGED
        if self._last_move_x is None:
            self._last_move_x = tx.copy()
        moved = np.abs(tx - self._last_move_x) > 2 * self.grid.dx
        self._last_move_x = np.where(moved, tx, self._last_move_x)
        self._last_move_t = np.where(moved, self.t, self._last_move_t)
        end = tx >= self.grid.W - self.cfg.geometry.end_margin
        self.status[live & end] = REACHED_END
        still = live & ~end & (self.status != REACHED_END)
        arrested = (self.t - self._last_move_t) >= self.cfg.time.arrest_time
        self.status[still & arrested] = ARRESTED
        self.status[still & ~arrested] = RUNNING

    def _snapshot(self, stream: bool = True) -> None:
        s = self.state
        Wc, _ = strain_energy(self.model, s.u, need_stress=False)
        Wn = cell_avg_T(Wc, self.model.st) / self.model.area
        dead = self.status == DIVERGED

        def host(x):
            a = x.detach().float().cpu().numpy()
            a[dead] = np.nan
            return a

        fields = {"phi": host(s.phi[:, 0]), "strain_energy": host(Wn[:, 0]), "ux": host(s.u[:, 0]),
                  "uy": host(s.u[:, 1])}
        self.snapshots.append((self.t, fields))
        if stream and self._streams is not None:
            self._streams.snapshot(self.t, fields)

    def done(self) -> bool:
        """True when every member has reached the end or diverged (arrested members may restart)."""
        return bool(np.all((self.status == REACHED_END) | (self.status == DIVERGED)))

    # checkpoints ----------------------------------------------------------------------
    def checkpoint_payload(self) -> dict[str, Any]:
        """Everything a resumed run needs to continue bitwise (tensors, str, int, float only)."""
        def f64(a) -> torch.Tensor:
            return torch.as_tensor(np.asarray(a, dtype=np.float64))

        last_tip = self._last_tip if self._last_tip is not None else (np.full(len(self.members), np.nan),) * 2
        host = {"status": torch.as_tensor(self.status.astype(np.int64)), "diverged_time": f64(self.diverged_time),
                "d": f64(self._d), "last_tip_x": f64(last_tip[0]), "last_tip_y": f64(last_tip[1]),
                "has_last_tip": self._last_tip is not None, "last_move_t": f64(self._last_move_t),
                "last_move_x": f64(self._last_move_x if self._last_move_x is not None else np.full(len(self.members), np.nan)),
                "has_last_move_x": self._last_move_x is not None}
        series = {"time": f64(self.series.time), "status": torch.as_tensor(np.array(self.series.status, dtype=np.int64))}
        for k, rows in self.series.rows.items():
            series[k] = f64(rows)
        return {"config_yaml": OmegaConf.to_yaml(self.cfg, resolve=True), "step": int(self.step), "t": float(self.t),
                "state": {k: getattr(self.state, k).detach().cpu() for k in STATE_FIELDS}, "host": host,
                "series": series, "rng": rng_state(),
                "relax_iterations": int(self.relax_info["iterations"])}

    def save_checkpoint(self, path: str | Path | None = None) -> Path:
        """Write a checkpoint (default: ``checkpoint.pt`` beside ``output.path``) atomically; return its path."""
        path = Path(path) if path is not None else self.checkpoint_file
        if path is None:
            raise ValueError("no checkpoint path: set output.path or pass a path")
        out, secs, size = save_checkpoint(path, self.checkpoint_payload())
        self.checkpoints.append({"t": self.t, "seconds": secs, "bytes": size})
        log.info("checkpoint at t = %.4g tau: %s (%.3g MB in %.2f s)", self.t, out, size / 1e6, secs)
        return out

    @property
    def checkpoint_file(self) -> Path | None:
        """Where periodic checkpoints go: beside ``output.path`` (None without an output path)."""
        p = self.cfg.output.path
        return Path(p).with_name(CHECKPOINT_FILENAME) if p else None

    def _resume(self, ck: dict[str, Any]) -> None:
        old = OmegaConf.to_container(OmegaConf.create(ck["config_yaml"]), resolve=True)
        new = OmegaConf.to_container(self.cfg, resolve=True)
        diff = config_diff(old, new)
        if diff:
            flat_old, flat_new = flatten(old), flatten(new)
            detail = "; ".join(f"{k}: checkpoint {flat_old.get(k, '<absent>')!r}, now {flat_new.get(k, '<absent>')!r}"
                               for k in diff)
            raise ConfigError(f"resume={self.cfg.resume!r}: the checkpoint was written with a different config "
                              f"({detail}); only output.*, time.* and solver.* keys may change on resume")
        st = ck["state"]
        self.state = State(**{k: st[k].to(device=self.device, dtype=self.dtype) for k in STATE_FIELDS})
        self.step = int(ck["step"])
        self.t = float(ck["t"])
        if self.step * self.dt != self.t:  # time.dt changed on resume: count time from the checkpoint
            self._t_base, self._step_base = self.t, self.step
        h = ck["host"]
        self.status = h["status"].numpy().astype(np.int8)
        self.diverged_time = h["diverged_time"].numpy().copy()
        self._d = h["d"].numpy().copy()
        self._last_tip = (h["last_tip_x"].numpy().copy(), h["last_tip_y"].numpy().copy()) if h["has_last_tip"] else None
        self._last_move_t = h["last_move_t"].numpy().copy()
        self._last_move_x = h["last_move_x"].numpy().copy() if h["has_last_move_x"] else None
        ser = ck["series"]
        self.series = _Series(time=[float(x) for x in ser["time"]], status=[r for r in ser["status"].numpy().astype(np.int8)])
        self.series.rows = {k: [r for r in v.numpy()] for k, v in ser.items() if k not in ("time", "status")}
        set_rng_state(ck["rng"])
        self.relax_info = {"iterations": int(ck.get("relax_iterations", 0)), "residual": float("nan")}
        self.resumed_from = ck["path"]
        self.snapshots = self._old_snapshots(old, ck["path"])
        log.info("resumed from %s at t = %.6g tau (step %d)", ck["path"], self.t, self.step)

    def _old_snapshots(self, old_cfg: dict[str, Any], ck_path: str) -> list[tuple[float, dict[str, np.ndarray]]]:
        """Snapshots at requested times up to the checkpoint, from the old run's complete or partial file."""
        from torchfrac.output.stream import partial_paths, read_snapshots

        wanted = sorted(float(t) for t in old_cfg["output"]["snapshot_times"] if float(t) <= self.t + 1e-9)
        if not wanted:
            return []
        old_path = old_cfg["output"]["path"]
        if old_path is None:
            log.warning("resume: the checkpoint's run had no output.path; snapshots before t = %.4g are lost", self.t)
            return []
        final = Path(old_path)
        if not final.is_absolute() and not final.exists():
            final = Path(ck_path).parent / final.name
        candidates = [final, partial_paths(final)[1]]
        for c in candidates:
            if c.exists():
                snaps = [s for s in read_snapshots(c, self.t) if any(abs(s[0] - w) < 1e-9 for w in wanted)]
                if len(snaps) == len(wanted):
                    return snaps
        log.warning("resume: snapshots at t = %s tau were not found beside the checkpoint (%s); they are lost",
                    wanted, ", ".join(str(c) for c in candidates))
        return []

    # the loop -------------------------------------------------------------------------
    def run(self, progress: bool | None = None):
        """Run to ``time.t_end`` or until every member has reached the end or diverged; return the Dataset.

        With ``output.path`` set, the time series and snapshots stream to ``*.partial.nc`` files as the run
        goes, checkpoints are written every ``output.checkpoint_interval`` tau and at the end, and the
        complete NetCDF (and PNG) is written at the end, also when the run fails or is interrupted by
        SIGINT/SIGTERM (``run_status`` says which).
        """
        cfg = self.cfg
        steps_per_out = max(1, round(cfg.output.interval / self.dt))
        n_total = self._step_base + math.ceil((cfg.time.t_end - self._t_base) / self.dt - 1e-9)
        snap_times = sorted(float(t) for t in cfg.output.snapshot_times if float(t) > self.t + 1e-9)
        ck_every = cfg.output.checkpoint_interval
        next_ck = (math.floor(self.t / ck_every + 1e-9) + 1) * ck_every if ck_every else math.inf
        show = cfg.output.progress if progress is None else progress
        self._stepper()  # before the clock: may build the fused CPU kernel (once per machine)
        bar = _Progress(cfg.time.t_end, enabled=show, members=len(self.members), t0=self.t)
        wall0 = _time.perf_counter()
        self.run_status = "running"
        self._open_streams()
        try:
            with StopOnSignals() as stop:
                if not self.series.time:
                    self._sample()
                while self.step < n_total and not self.done() and stop.received is None:
                    n = min(steps_per_out, n_total - self.step)
                    self.advance(n)
                    self._sample()
                    while snap_times and self.t >= snap_times[0] - 1e-9:
                        snap_times.pop(0)
                        self._snapshot()
                    if self.checkpoint_file is not None and self.t >= next_ck - 1e-9:
                        self.save_checkpoint()
                        next_ck = (math.floor(self.t / ck_every + 1e-9) + 1) * ck_every
                    bar.update(self.t, self.series.rows["tip_x"][-1], self._speeds())
            bar.close()
            self.run_status = f"interrupted by {stop.name}" if stop.received is not None else "completed"
            if stop.received is None and (not self.snapshots or self.snapshots[-1][0] != self.t):
                self._snapshot(stream=False)
            if self.checkpoint_file is not None:
                self.save_checkpoint()
        except BaseException as e:
            bar.close()
            self.run_status = f"failed: {type(e).__name__}: {e}"
            self.wall_time = _time.perf_counter() - wall0
            try:
                self._finish()
            except Exception as e2:  # noqa: BLE001 - the original error is re-raised below
                log.error("could not write the output of the failed run: %s", e2)
            raise
        self.wall_time = _time.perf_counter() - wall0
        return self._finish()

    def _open_streams(self) -> None:
        self._streams = None
        if not self.cfg.output.path:
            return
        from torchfrac.output.netcdf import SERIES_ATTRS
        from torchfrac.output.stream import RunStreams

        x, y = self.grid.coords()
        self._streams = RunStreams(self.cfg.output.path, self._member_coords(), x.numpy(), y.numpy(),
                                   OmegaConf.to_yaml(self.cfg, resolve=True), SERIES_ATTRS)
        for t, st, i in zip(self.series.time, self.series.status, range(len(self.series.time))):
            self._streams.sample(t, {k: v[i] for k, v in self.series.rows.items()}, st)
        for t, fields in self.snapshots:
            self._streams.snapshot(t, fields)

    def _finish(self):
        """Build the Dataset; with an output path write the complete file (and PNG), then drop the streams."""
        ds = self.dataset()
        if self.cfg.output.path:
            save(ds, self.cfg.output.path, self.cfg.output.plot)
            if self._streams is not None:
                self._streams.remove()
        elif self._streams is not None:
            self._streams.close()
        self._streams = None
        return ds

    def _speeds(self) -> np.ndarray:
        t = self.series.time
        if len(t) < 2:
            return np.zeros(len(self.members))
        x = self.series.rows["tip_x"]
        y = self.series.rows["tip_y"]
        dt = t[-1] - t[-2]
        return np.hypot(x[-1] - x[-2], y[-1] - y[-2]) / dt / self.beta

    def _member_coords(self) -> dict[str, np.ndarray]:
        return {
            "G0_over_Gamma0": np.array([m.G0_over_Gamma0 for m in self.members]),
            "ell0_over_xi": np.array([m.ell0_over_xi for m in self.members]),
            "ec_over_mu": self.ec,
            "beta": self.beta,
            "seed": np.array([m.seed for m in self.members], dtype=np.int64),
            "eps_yy": self.eps,
        }

    def dataset(self):
        """The run so far as an xarray Dataset (see README for the schema)."""
        from torchfrac.output import RunRecord, build_dataset

        t = np.asarray(self.series.time)
        series = {k: np.stack(v, axis=1) for k, v in self.series.rows.items()}
        cs = self.beta[:, None]
        if len(t) >= 2:
            vx = np.gradient(series["tip_x"], t, axis=1) / cs
            vy = np.gradient(series["tip_y"], t, axis=1) / cs
        else:
            vx = np.zeros_like(series["tip_x"])
            vy = np.zeros_like(series["tip_y"])
        series.update(vx=vx, vy=vy, v=np.hypot(vx, vy))
        members = self._member_coords()
        snaps = None
        if self.snapshots:
            x, y = self.grid.coords()
            snaps = {"time": np.array([s[0] for s in self.snapshots]), "x": x.numpy(), "y": y.numpy()}
            for k in ("phi", "strain_energy", "ux", "uy"):
                snaps[k] = np.stack([s[1][k] for s in self.snapshots])
        cfg = self.cfg
        attrs = {
            "dx": self.grid.dx, "H": self.grid.H, "W": self.grid.W, "nx": self.grid.nx, "ny": self.grid.ny,
            "dt": self.dt, "elasticity": cfg.material.elasticity, "mass": cfg.material.mass,
            "J_min": cfg.material.J_min, "J_guard": cfg.material.J_guard, "residual": cfg.material.residual,
            "void_quench": int(cfg.material.void_quench), "phi_keep": cfg.time.phi_keep, "dtype": cfg.dtype,
            "device": str(self.device), "scheme": "velocity Verlet (momentum form) + explicit midpoint phi",
            "dt_limit_elastic": self.limits["elastic"], "dt_limit_compressed": self.limits["compressed"],
            "dt_limit_phi": self.limits["phi"],
            "relax_iterations": int(self.relax_info["iterations"]),
            "command": " ".join(sys.argv),
            "run_status": self.run_status,
            "steps": int(self.step),
        }
        if self.resumed_from:
            attrs["resumed_from"] = self.resumed_from
        rec = RunRecord(time=t, members=members, series=series, status=np.stack(self.series.status, axis=1),
                        diverged_time=self.diverged_time, snapshots=snaps,
                        config_yaml=OmegaConf.to_yaml(self.cfg, resolve=True), attrs=attrs)
        return build_dataset(rec)


class _Progress:
    """tqdm bar on a terminal, log lines otherwise."""

    def __init__(self, t_end: float, enabled: bool, members: int, t0: float = 0.0):
        self.enabled = enabled
        self.t_end = t_end
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.last_log = 0.0
        if enabled and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=t_end, initial=t0, unit="tau", desc="torchfrac", leave=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.1f} tau [{elapsed}<{remaining}] {postfix}")

    def update(self, t: float, tips: np.ndarray, speeds: np.ndarray) -> None:
        if not self.enabled:
            return
        info = " ".join(f"[{i}] x={x:.1f} v={v:.2f}" for i, (x, v) in enumerate(zip(tips[:4], speeds[:4])))
        if len(tips) > 4:
            info += f" ... ({len(tips)} members)"
        if self.bar is not None:
            self.bar.n = min(t, self.t_end)
            self.bar.set_postfix_str(info + " (x in xi, v in c_s)", refresh=True)
        elif _time.monotonic() - self.last_log > 10.0:
            self.last_log = _time.monotonic()
            log.info("t = %.1f / %.1f tau: %s (x in xi, v in c_s)", t, self.t_end, info)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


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


def _check_output_path(path: str | None) -> None:
    """A writable ``*.nc`` file path (its directory is created), checked before any work."""
    if path is None:
        return
    p = Path(path)
    if p.suffix != ".nc" or p.is_dir():
        raise ConfigError(f"output.path={path!r} must name a .nc file (not a directory)")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"output.path={path!r}: cannot create its directory ({e.strerror})") from None
    if not os.access(p.parent, os.W_OK):
        raise ConfigError(f"output.path={path!r}: its directory is not writable")


def estimate_sizes(sim: Simulation) -> dict[str, float]:
    """Upper bounds (bytes, uncompressed) of what a run writes and holds in memory, before it starts."""
    cfg, g = sim.cfg, sim.grid
    B, nodes = len(sim.members), g.nx * g.ny
    item = 4 if cfg.dtype == "float32" else 8
    n_samples = math.ceil(cfg.time.t_end / cfg.output.interval) + 1
    series = n_samples * B * 16 * 8
    n_req = sum(1 for t in cfg.output.snapshot_times if float(t) <= cfg.time.t_end)
    snap_one = B * 4 * nodes * 4
    final_file = series + (n_req + 1) * snap_one
    checkpoint = B * 9 * nodes * item + series
    streams = series + n_req * snap_one
    writes_checkpoints = cfg.output.checkpoint_interval is not None or cfg.output.path is not None
    output = final_file + streams + (2 * checkpoint if writes_checkpoints else 0)
    work = max(STEP_FIELDS * item, RELAX_FIELDS * 8 if cfg.init.relax and not cfg.resume else 0)
    memory = B * nodes * work + (n_req + 1) * snap_one
    return {"output_bytes": float(output), "file_bytes": float(final_file), "checkpoint_bytes": float(checkpoint),
            "snapshot_bytes": float(snap_one), "memory_bytes": float(memory)}


def _describe_sizes(sz: dict[str, float]) -> str:
    def mb(x: float) -> str:
        return f"{x / 1e6:.3g} MB"

    return (f"output {mb(sz['output_bytes'])} on disk at most (NetCDF {mb(sz['file_bytes'])} before compression, "
            f"{mb(sz['snapshot_bytes'])} per snapshot, checkpoint {mb(sz['checkpoint_bytes'])}), "
            f"memory about {mb(sz['memory_bytes'])}")
