"""Simulation: builds model and state from a config, runs the loop, records diagnostics.

The step loop runs on tensors only; the host reads the state (tip, energies,
finiteness) once per output interval.
"""

from __future__ import annotations

import logging
import math
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf

from torchfrac import diagnostics
from torchfrac.config import Member, Resolved, resolve
from torchfrac.fast import make_advance
from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, seed_crack_phi, stretched_u
from torchfrac.grid import cell_avg_T
from torchfrac.model import Model, make_model, strain_energy
from torchfrac.relax import relax
from torchfrac.stability import check_dt, dt_limits
from torchfrac.state import State
from torchfrac.stepper import init_fn

log = logging.getLogger("torchfrac")

RUNNING, ARRESTED, REACHED_END, DIVERGED = 0, 1, 2, 3
STATUS_NAMES = ("running", "arrested", "reached_end", "diverged")
MIN_CELLS_ACROSS = 20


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
        if self.grid.ny - 1 < MIN_CELLS_ACROSS:
            raise ValueError(
                f"geometry.H={g.H} gives {self.grid.ny - 1} cells across the strip; at least {MIN_CELLS_ACROSS} are needed"
            )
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
        check_dt(self.dt, self.limits)
        self.model = self._model(self.dtype)
        self.tip_x0 = g.crack_tip * self.grid.W
        self.state = self._initial_state()
        self.t = 0.0
        self.step = 0
        self.status = np.full(len(self.members), RUNNING, dtype=np.int8)
        self.diverged_time = np.full(len(self.members), np.nan)
        self.series = _Series()
        self.snapshots: list[tuple[float, dict[str, np.ndarray]]] = []
        self._d = np.zeros(len(self.members))
        self._last_tip: tuple[np.ndarray, np.ndarray] | None = None
        self._last_move_t = np.zeros(len(self.members))
        self._last_move_x = None

    @classmethod
    def from_config(cls, cfg: Any) -> Simulation:
        """Validate ``cfg`` (DictConfig or dict) and build the simulation."""
        return cls(resolve(cfg))

    # construction -----------------------------------------------------------------
    def _model(self, dtype: torch.dtype) -> Model:
        m = self.cfg.material
        return make_model(self.grid, self.ec, self.beta, elasticity=m.elasticity, mass=m.mass, j_min=m.J_min, j_guard=m.J_guard,
                          residual=m.residual, free=free_mask(self.grid, dtype, self.device), dtype=dtype,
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
        self.relax_info = {"iterations": 0, "residual": float("nan")}
        if self.cfg.init.relax:
            m64 = self._model(torch.float64)
            u, self.relax_info = relax(m64, u, phi, tol=self.cfg.init.relax_tol, max_iter=self.cfg.init.relax_max_iter)
        u = u.to(self.dtype)
        phi = phi.to(self.dtype)
        return init_fn(self.model, u, torch.zeros_like(u), phi)

    # stepping -----------------------------------------------------------------------
    def advance(self, n_steps: int) -> State:
        """Advance every member by ``n_steps`` steps of ``time.dt``."""
        if getattr(self, "_advance", (None,))[0] is not self.model:  # solver.compile path, built on first use
            self._advance = (self.model, make_advance(self.model, self.dt, self.cfg.solver.compile))
        self.state = self._advance[1](self.state, int(n_steps))
        self.step += int(n_steps)
        self.t = self.step * self.dt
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
                log.warning("member %d diverged at t = %.4g tau (non-finite fields)", b, self.t)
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

    def _snapshot(self) -> None:
        s = self.state
        Wc, _ = strain_energy(self.model, s.u, need_stress=False)
        Wn = cell_avg_T(Wc, self.model.st) / self.model.area

        def host(x):
            return x.detach().float().cpu().numpy()

        self.snapshots.append((self.t, {"phi": host(s.phi[:, 0]), "strain_energy": host(Wn[:, 0]),
                                        "ux": host(s.u[:, 0]), "uy": host(s.u[:, 1])}))

    def done(self) -> bool:
        """True when every member has reached the end or diverged (arrested members may restart)."""
        return bool(np.all((self.status == REACHED_END) | (self.status == DIVERGED)))

    # the loop -------------------------------------------------------------------------
    def run(self, progress: bool | None = None):
        """Run to ``time.t_end`` or until every member has reached the end or diverged; return the Dataset."""
        cfg = self.cfg
        steps_per_out = max(1, round(cfg.output.interval / self.dt))
        n_total = math.ceil(cfg.time.t_end / self.dt - 1e-9)
        snap_times = sorted(float(t) for t in cfg.output.snapshot_times)
        show = cfg.output.progress if progress is None else progress
        bar = _Progress(cfg.time.t_end, enabled=show, members=len(self.members))
        wall0 = _time.perf_counter()
        if not self.series.time:
            self._sample()
        while self.step < n_total and not self.done():
            n = min(steps_per_out, n_total - self.step)
            self.advance(n)
            self._sample()
            while snap_times and self.t >= snap_times[0] - 1e-9:
                snap_times.pop(0)
                self._snapshot()
            bar.update(self.t, self.series.rows["tip_x"][-1], self._speeds())
        if not self.snapshots or self.snapshots[-1][0] != self.t:
            self._snapshot()
        bar.close()
        self.wall_time = _time.perf_counter() - wall0
        ds = self.dataset()
        return ds

    def _speeds(self) -> np.ndarray:
        t = self.series.time
        if len(t) < 2:
            return np.zeros(len(self.members))
        x = self.series.rows["tip_x"]
        y = self.series.rows["tip_y"]
        dt = t[-1] - t[-2]
        return np.hypot(x[-1] - x[-2], y[-1] - y[-2]) / dt / self.beta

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
        members = {
            "G0_over_Gamma0": np.array([m.G0_over_Gamma0 for m in self.members]),
            "ell0_over_xi": np.array([m.ell0_over_xi for m in self.members]),
            "ec_over_mu": self.ec,
            "beta": self.beta,
            "seed": np.array([m.seed for m in self.members], dtype=np.int64),
            "eps_yy": self.eps,
        }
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
            "J_min": cfg.material.J_min, "J_guard": cfg.material.J_guard, "residual": cfg.material.residual, "dtype": cfg.dtype,
            "device": str(self.device), "scheme": "velocity Verlet (momentum form) + explicit midpoint phi",
            "dt_limit_elastic": self.limits["elastic"], "dt_limit_compressed": self.limits["compressed"],
            "dt_limit_phi": self.limits["phi"],
            "relax_iterations": int(self.relax_info["iterations"]),
            "command": " ".join(sys.argv),
        }
        rec = RunRecord(time=t, members=members, series=series, status=np.stack(self.series.status, axis=1),
                        diverged_time=self.diverged_time, snapshots=snaps,
                        config_yaml=OmegaConf.to_yaml(self.cfg, resolve=True), attrs=attrs)
        return build_dataset(rec)


class _Progress:
    """tqdm bar on a terminal, log lines otherwise."""

    def __init__(self, t_end: float, enabled: bool, members: int):
        self.enabled = enabled
        self.t_end = t_end
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.last_log = 0.0
        if enabled and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=t_end, unit="tau", desc="torchfrac", leave=True,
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
    """Run a config to the end and return its Dataset; writes NetCDF (and PNG) when a path is set."""
    sim = Simulation.from_config(cfg)
    ds = sim.run()
    out = path if path is not None else sim.cfg.output.path
    if out:
        save(ds, out, sim.cfg.output.plot)
    return ds
