"""What a run is made of before its loop starts: :func:`build` turns a resolved config into the geometry, grid,
per-member loads, dt limits, output sizes and model (:class:`Built`); :func:`start` makes the state at t = 0
(``init.start``: released, relaxed or preloaded; docs/numerics.md, "Initial state"). Simulation
(torchfrac.simulation) calls both, or resumes from a checkpoint instead of :func:`start`."""

from __future__ import annotations

import logging
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from torchfrac import start_file
from torchfrac.callbacks.ramp import stretch
from torchfrac.config import ConfigError, Member, Resolved, snapshot_schedule
from torchfrac.geometry import background_strain, ec_over_mu, free_mask, grid_from_lengths, make_geometry, stretched_u
from torchfrac.geometry.noise import apply_noise
from torchfrac.grid import Grid
from torchfrac.model import Model, make_model
from torchfrac.relax import relax_joint, relax_pausable
from torchfrac.stability import WAKE_STRETCH, check_dt, dt_limits, wake_dt_limit
from torchfrac.state import State
from torchfrac.stepper import init_fn

log = logging.getLogger("torchfrac")

# Peak working sets per member and node, in fields of the run's dtype (stepping, eager) and in float64 fields
# (the static relaxation), measured with ru_maxrss on a 165k-node, 2-member strip (docs/numerics.md).
STEP_FIELDS = 130
RELAX_FIELDS = 190
# Default size of the J-integral contour (half length and half height) as a fraction of H.
J_SIZE_OVER_H = 0.2


def pick_device(name: str) -> torch.device:
    """``auto`` picks CUDA when present; ``cuda`` without a GPU is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device='cuda' but no CUDA device is available; use device=auto or device=cpu")
    return torch.device(name)


@dataclass
class Built:
    """A run's fixed parts: ``eps`` the background strain eps_yy of each member's load G0/Gamma0, ``ec`` e_c/mu
    (from ell0/xi), ``beta`` c_s (xi/tau), ``dt`` (tau) with its stability ``limits`` and ``wake_limit`` (tau),
    the J-integral contour's half sizes (xi), the output ``sizes`` (bytes), the ``model``, and ``tip_x0`` the seed
    tip's x (xi)."""

    cfg: DictConfig
    members: tuple[Member, ...]
    device: torch.device
    dtype: torch.dtype
    geometry: Any
    grid: Grid
    eps: np.ndarray
    ec: np.ndarray
    beta: np.ndarray
    dt: float
    limits: dict[str, float]
    wake_limit: float
    J_half_length: float
    J_half_height: float
    sizes: dict[str, float]
    model: Model
    tip_x0: float


@dataclass
class Start:
    """The state at t = 0, the relaxation's report, and the strains of the load ramp: ``eps_start`` where it
    starts (the preload's, else the load's) and ``eps_applied`` the strain the state carries."""

    state: State
    relax_info: dict[str, Any]
    eps_start: np.ndarray
    eps_applied: np.ndarray


def model_for(cfg: DictConfig, grid: Grid, geometry: Any, ec: np.ndarray, beta: np.ndarray, dtype: torch.dtype,
              device: torch.device) -> Model:
    """The model of the config's material and scheme on ``grid`` (a treadmill holds its right column)."""
    m = cfg.material
    return make_model(grid, ec, beta, elasticity=m.elasticity, mass=m.mass, j_min=m.J_min, j_guard=m.J_guard,
                      residual=m.residual, void_quench=m.void_quench, phi_keep=cfg.time.phi_keep,
                      free=free_mask(grid, dtype, device, hold_right=geometry.moving_window), dtype=dtype,
                      stencil=cfg.grid.stencil, device=device)


def _check_dt(cfg: DictConfig, dt: float, limits: dict[str, float], wake_limit: float) -> None:
    """Refuse a dt above a stability limit (``time.check_dt``), naming the keys the limits follow from; warn above
    the wake limit."""
    if cfg.time.check_dt:
        m = cfg.material
        try:
            check_dt(dt, limits)
        except ConfigError as e:
            raise ConfigError(f"{e} (the limits follow from grid.dx={cfg.grid.dx}, material.beta={m.beta}, "
                              f"material.elasticity={m.elasticity}, material.mass={m.mass}, material.J_min={m.J_min}, "
                              f"material.J_guard={m.J_guard} and the load's strain)") from None
    elif any(dt > v for v in limits.values()):
        log.warning("time.dt=%g tau is above a stability limit (%s) and time.check_dt=false: members may diverge",
                    dt, ", ".join(f"{k} {v:.4g}" for k, v in limits.items()))
    if dt > wake_limit:
        log.warning("time.dt=%g tau is above the wake limit %.4g tau: the limit of cells squeezed to det F ~ "
                    "J_min while stretched %gx across, which form behind a fast crack's tip (with "
                    "material.J_min=0.1 a steady crack blew up so at dt = 0.005, docs/numerics.md, \"The wake "
                    "limit\"); the energy watchdog flags a member that does; time.dt <= %.3g stays below it",
                    dt, wake_limit, WAKE_STRETCH, wake_limit)


def build(resolved: Resolved) -> Built:
    """Everything but the state: refuses a dt above the stability limits (``time.check_dt``), an output path that
    cannot be written and a run above ``output.max_bytes`` before any work."""
    cfg, members = resolved.cfg, resolved.members
    device = pick_device(cfg.device)
    dtype = torch.float32 if cfg.dtype == "float32" else torch.float64
    g, m = cfg.geometry, cfg.material
    geometry = make_geometry(g)
    grid = grid_from_lengths(g.H, g.W, cfg.grid.dx)
    if (grid.ny - 1) % 2 == 0:
        log.warning("geometry.H=%g is an even number of cells (%d): the crack line is a node row; an odd number "
                    "of cells (e.g. geometry.H=%g) puts it between rows (recommended, docs/numerics.md)",
                    g.H, grid.ny - 1, (grid.ny) * grid.dx)
    eps = np.array([background_strain(mb.G0_over_Gamma0, mb.ell0_over_xi, grid.H, m.elasticity, m.J_min)
                    for mb in members])
    ec = np.array([ec_over_mu(mb.ell0_over_xi) for mb in members])
    beta = np.array([mb.beta for mb in members])
    dt = float(cfg.time.dt)
    limits = dt_limits(grid.dx, beta, eps, m.elasticity, m.mass, m.J_min, m.J_guard)
    wake_limit = wake_dt_limit(grid.dx, beta, m.elasticity, m.mass, m.J_min, m.J_guard)
    _check_dt(cfg, dt, limits, wake_limit)
    dg = cfg.diagnostics
    J_half_length = float(dg.J_half_length) if dg.J_half_length is not None else J_SIZE_OVER_H * grid.H
    J_half_height = float(dg.J_half_height) if dg.J_half_height is not None else J_SIZE_OVER_H * grid.H
    check_output_path(cfg.output.path)
    sizes = sizes_of(cfg, len(members), grid)
    limit = cfg.output.max_bytes
    if limit is not None and sizes["output_bytes"] > limit:
        raise ConfigError(
            f"output.max_bytes={limit:.4g}: this run would write about {sizes['output_bytes']:.4g} bytes "
            f"({describe_sizes(sizes)}); fewer output.snapshot_times, a longer output.snapshot_interval, "
            f"a smaller grid or a larger output.max_bytes (null: no limit) are the ways out")
    log.info("estimated sizes: %s", describe_sizes(sizes))
    model = model_for(cfg, grid, geometry, ec, beta, dtype, device)
    return Built(cfg=cfg, members=members, device=device, dtype=dtype, geometry=geometry, grid=grid, eps=eps, ec=ec,
                 beta=beta, dt=dt, limits=limits, wake_limit=wake_limit, J_half_length=J_half_length,
                 J_half_height=J_half_height, sizes=sizes, model=model, tip_x0=geometry.seed_tip(grid))


def initial_phi(b: Built) -> torch.Tensor:
    """Seed crack of the geometry with each member's quenched noise, ``[B, 1, ny, nx]`` float64."""
    phi0 = b.geometry.seed_phi(b.grid)
    amp = float(b.cfg.noise.amplitude)
    rows = [apply_noise(phi0, amp, int(mb.seed)) for mb in b.members]
    return torch.from_numpy(np.stack(rows)[:, None]).to(torch.float64)


def start(b: Built) -> Start:
    """The state at t = 0 (``init.start``): ``released`` the uniform stretch u = (0, eps y) with the seed crack;
    ``relaxed`` u relaxed at the load with phi held; ``preload`` u and phi relaxed together at G0/Gamma0 =
    min(load, init.preload), then stretched to the load by the ramp (at once for ``init.ramp_time`` <= 0). The
    relaxations (float64) go through the in-process memo (torchfrac.start_cache) and, with an ``output.path``,
    are saved beside it as they go (torchfrac.start_file: a stopped start goes on from there); a SIGINT/SIGTERM
    during them raises StartInterrupted."""
    cfg, grid, dev = b.cfg, b.grid, b.device
    ini, m = cfg.init, cfg.material
    phi = initial_phi(b).to(dev)
    eps_t = torch.tensor(b.eps, dtype=torch.float64, device=dev)
    kw = {"tol": ini.relax_tol, "max_iter": ini.relax_max_iter, "multigrid": ini.multigrid}
    m64 = model_for(cfg, grid, b.geometry, b.ec, b.beta, torch.float64, dev) if ini.start != "released" else None
    info: dict[str, Any] = {"iterations": 0, "residual": float("nan")}
    eps_start, eps_applied = b.eps.copy(), b.eps.copy()
    how = "computed"
    saved = {"path": start_file.path_for(cfg.output.path), "every": cfg.output.checkpoint_wall_interval}
    if ini.start == "released":
        u = stretched_u(grid, eps_t)
    elif ini.start == "relaxed":
        (u, info), how = start_file.relaxation(relax_pausable, m64, stretched_u(grid, eps_t), phi, **saved, **kw)
    else:
        G_s = np.minimum([mb.G0_over_Gamma0 for mb in b.members], ini.preload)
        eps_s = np.array([background_strain(gs, mb.ell0_over_xi, grid.H, m.elasticity, m.J_min)
                          for gs, mb in zip(G_s, b.members)])
        eps_s = torch.tensor(eps_s, dtype=torch.float64, device=dev)
        (u, phi, joint), how = start_file.relaxation(relax_joint, m64, stretched_u(grid, eps_s), phi,
                                                     phi_tol=ini.phi_tol, seed_cycles=int(ini.seed_max_cycles) or None,
                                                     **saved, **kw)
        info = {**joint, "preload": G_s}
        if joint.get("seed_cycles") is not None and joint["seed_cycles"] >= ini.seed_max_cycles > 0 \
                and not joint["seed_residual"] <= ini.relax_tol:
            log.info("init: the first relaxation of u (at the seed crack) stopped at its cap of %d V-cycles "
                     "(init.seed_max_cycles), at residual %.2g; the last one went to %.2g (init.relax_tol=%g)",
                     ini.seed_max_cycles, joint["seed_residual"], joint["residual"], ini.relax_tol)
        if not joint["converged"]:
            log.warning("init.start=preload: the seed crack did not come to rest at G0/Gamma0 = %s within %d "
                        "relaxations (largest phi change %.3g > init.phi_tol=%g): the preload is above the "
                        "threshold of the discrete model; lower init.preload", G_s, joint["outer"],
                        joint["phi_change"], ini.phi_tol)
        eps_start = np.asarray(eps_s.cpu().numpy(), dtype=np.float64).copy()
        eps_applied = eps_start.copy()
        if ini.ramp_time <= 0:
            u = stretch(grid, u, b.eps - eps_applied)
            eps_applied = b.eps.copy()
    if how == "memo":
        log.info("init: the static relaxation of this start is reused from an identical start earlier in this "
                 "process (torchfrac.start_cache; TORCHFRAC_START_CACHE=0 turns it off)")
    elif how == "store":
        log.info("init: the static relaxation of this start is another run's, from the start store %s "
                 "(torchfrac.start_file, %s)", os.environ.get(start_file.STORE_ENV), start_file.STORE_ENV)
    elif how == "file":
        log.info("init: the static relaxation of this start is the one saved in %s (torchfrac.start_file)",
                 saved["path"])
    if ini.start != "released" and not info["residual"] <= ini.relax_tol:
        log.warning("init: the relaxation stopped after %d iterations at relative residual %.3g > "
                    "init.relax_tol=%g: the run starts from a state that is not in equilibrium (raise "
                    "init.relax_max_iter)", info["iterations"], info["residual"], ini.relax_tol)
    u, phi = u.to(b.dtype), phi.to(b.dtype)
    return Start(state=init_fn(b.model, u, torch.zeros_like(u), phi), relax_info=info, eps_start=eps_start,
                 eps_applied=eps_applied)


def member_coords(run: Any) -> dict[str, np.ndarray]:
    """The member coordinates of the run's files (a Built or a Simulation): G0/Gamma0, ell0/xi, e_c/mu, beta (c_s,
    xi/tau), the noise seed and eps_yy, each [B]."""
    return {
        "G0_over_Gamma0": np.array([m.G0_over_Gamma0 for m in run.members]),
        "ell0_over_xi": np.array([m.ell0_over_xi for m in run.members]),
        "ec_over_mu": run.ec,
        "beta": run.beta,
        "seed": np.array([m.seed for m in run.members], dtype=np.int64),
        "eps_yy": run.eps,
    }


def run_attrs(run: Any, relax_info: dict[str, Any], resumed_from: str | None) -> dict[str, object]:
    """The run's global attributes apart from its status (grid, scheme, numerics, start, command), as written into
    run.nc and into the partial stream (``run``: a Built or a Simulation)."""
    cfg, grid = run.cfg, run.grid
    attrs = {
        "geometry": run.geometry.kind,
        "dx": grid.dx, "H": grid.H, "W": grid.W, "nx": grid.nx, "ny": grid.ny,
        "dt": run.dt, "elasticity": cfg.material.elasticity, "mass": cfg.material.mass,
        "J_min": cfg.material.J_min, "J_guard": cfg.material.J_guard, "residual": cfg.material.residual,
        "void_quench": int(cfg.material.void_quench), "phi_keep": cfg.time.phi_keep, "dtype": cfg.dtype,
        "device": str(run.device), "scheme": "velocity Verlet (momentum form) + explicit midpoint phi",
        "dt_limit_elastic": run.limits["elastic"], "dt_limit_compressed": run.limits["compressed"],
        "dt_limit_phi": run.limits["phi"], "dt_limit_wake": run.wake_limit,
        "J_half_length": run.J_half_length, "J_half_height": run.J_half_height,
        "init_start": cfg.init.start, "init_preload": cfg.init.preload, "init_ramp_time": cfg.init.ramp_time,
        "relax_iterations": int(relax_info["iterations"]),
        "command": " ".join(sys.argv),
    }
    if run.geometry.moving_window:
        attrs["tip_window"] = run.geometry.tip_window
    if resumed_from:
        attrs["resumed_from"] = resumed_from
    return attrs


def check_output_path(path: str | None) -> None:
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


def estimate_sizes(run: Any) -> dict[str, float]:
    """:func:`sizes_of` a Built or a Simulation (anything with ``cfg``, ``members`` and ``grid``)."""
    return sizes_of(run.cfg, len(run.members), run.grid)


def sizes_of(cfg: DictConfig, B: int, g: Grid) -> dict[str, float]:
    """Upper bounds (bytes, uncompressed) of what a run of ``B`` members on grid ``g`` writes and holds in memory,
    before it starts."""
    nodes = g.nx * g.ny
    item = 4 if cfg.dtype == "float32" else 8
    n_samples = math.ceil(cfg.time.t_end / cfg.output.interval) + 1
    series = n_samples * B * 16 * 8
    n_req = len(snapshot_schedule(cfg.output.snapshot_times, cfg.output.snapshot_interval, cfg.time.t_end))
    snap_one = B * 4 * nodes * 4
    final_file = series + (n_req + 1) * snap_one
    checkpoint = B * 9 * nodes * item + series
    streams = series + n_req * snap_one
    writes_checkpoints = cfg.output.checkpoint_interval is not None or cfg.output.path is not None
    output = final_file + streams + (2 * checkpoint if writes_checkpoints else 0)
    work = max(STEP_FIELDS * item, RELAX_FIELDS * 8 if cfg.init.start != "released" and not cfg.resume else 0)
    memory = B * nodes * work + (n_req + 1) * snap_one
    return {"output_bytes": float(output), "file_bytes": float(final_file), "checkpoint_bytes": float(checkpoint),
            "snapshot_bytes": float(snap_one), "memory_bytes": float(memory)}


def describe_sizes(sz: dict[str, float]) -> str:
    """The sizes of :func:`estimate_sizes` in MB, for logs and errors."""
    def mb(x: float) -> str:
        return f"{x / 1e6:.3g} MB"

    return (f"output {mb(sz['output_bytes'])} on disk at most (NetCDF {mb(sz['file_bytes'])} before compression, "
            f"{mb(sz['snapshot_bytes'])} per snapshot, checkpoint {mb(sz['checkpoint_bytes'])}), "
            f"memory about {mb(sz['memory_bytes'])}")
