"""Configuration: dataclass schemas (registered in Hydra's ConfigStore) and validation.

The schemas make a wrong type or an unknown key fail at composition time;
:func:`resolve` then checks ranges and expands list-valued keys into batch
members (Cartesian product), before any work starts. Only this module and
``cli.py`` know Hydra; the solver never sees a DictConfig.
"""

from __future__ import annotations

import itertools
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from torchfrac.errors import ConfigError
from torchfrac.geometry import KINDS, grid_from_lengths


def _conf_dir() -> Path:
    """The Hydra config directory: ``torchfrac/conf`` in an installed wheel, ``conf/`` beside the package in a
    checkout (editable install)."""
    here = Path(__file__).resolve().parent
    packaged = here / "conf"
    return packaged if (packaged / "config.yaml").is_file() else here.parent / "conf"


CONF_DIR = _conf_dir()

# Keys whose value may be a list: each list adds a batch axis (Cartesian product).
BATCH_KEYS = ("load.G0_over_Gamma0", "material.ell0_over_xi", "material.beta", "noise.seed")
# Upper bounds of the float batch keys (far beyond the paper's range; they only keep the root finders sane).
BATCH_MAX = {"load.G0_over_Gamma0": 100.0, "material.ell0_over_xi": 100.0, "material.beta": 100.0}
MIN_CELLS_ACROSS = 20
START_MODES = ("preload", "relaxed", "released")


@dataclass
class MaterialConfig:
    """Material law and its parameters (paper symbols in docs/usage.md)."""

    elasticity: str = "neo_hookean"
    mass: str = "degraded"
    ell0_over_xi: Any = 0.29
    beta: Any = 0.28
    J_min: float = 0.2
    J_guard: float = 0.1
    residual: float = 1.0e-6
    void_quench: bool = True


@dataclass
class LoadConfig:
    G0_over_Gamma0: Any = 2.6


@dataclass
class GeometryConfig:
    """The strip H x W (xi) and its crack: ``kind`` strip (edge crack to ``crack_tip`` W), treadmill (the
    same, the window following the tip, kept at ``tip_window`` W, with absorbing end layers of
    ``sponge_width`` xi, null: W/10, and ``sponge_strength``) or centered (a seed of ``seed_length`` xi in
    the middle, two tips)."""

    kind: str = "strip"
    H: float = 20.37
    W: float = 39.9
    crack_tip: float = 0.3
    end_margin: float = 6.0
    tip_window: float = 0.5
    sponge_width: float | None = None
    sponge_strength: float = 10.0
    seed_length: float = 10.0


@dataclass
class DiagnosticsConfig:
    """The J-integral contour: a rectangle of half length ``J_half_length`` (ahead of and behind the tip)
    and half height ``J_half_height`` (xi) around the tip, moving with it; null: H/5. Tip-splitting:
    separate phi < 1/2 runs are counted in the node columns from ``branch_near`` to ``branch_far`` xi
    behind the most advanced point; two or more at ``split_samples`` consecutive samples is a split. The
    energy identity: a member whose ``energy_error`` (relative to its initial energy) passes ``energy_warn``
    is reported once, one that passes ``energy_diverged`` is flagged diverged and frozen."""

    J_half_length: float | None = None
    J_half_height: float | None = None
    branch_near: float = 2.0
    branch_far: float = 8.0
    split_samples: int = 2
    energy_warn: float = 0.01
    energy_diverged: float = 0.5


@dataclass
class GridConfig:
    dx: float = 0.21
    stencil: str = "shift"


@dataclass
class TimeConfig:
    dt: float = 0.005
    t_end: float = 200.0
    arrest_time: float = 40.0
    check_dt: bool = True
    phi_keep: float = 0.5


@dataclass
class NoiseConfig:
    amplitude: float = 0.0
    seed: Any = 0


@dataclass
class InitConfig:
    """How the run starts (docs/numerics.md, "Initial state"): ``start`` preload (the seed crack relaxed
    with u and phi at G0/Gamma0 = min(load, ``preload``), then the strip stretched uniformly to the load),
    relaxed (u relaxed at the load with the seed phi held) or released (the uniformly stretched strip);
    with preload the stretch rises smoothly over ``ramp_time`` tau (0: at once).
    ``relax_tol``: relative residual of every u relaxation; ``relax_max_iter``: its cap on fine-grid
    iterations; ``multigrid``: multigrid V-cycles (false: single-grid PCG); ``phi_tol``: the preload's
    phi relaxation ends when a tau of it changes no phi by more than this; ``seed_max_cycles``: the preload's
    first u relaxation (at the seed crack, before phi moves) stops after at most this many V-cycles
    (torchfrac.relax.relax_joint's ``seed_cycles``; 0: no cap)."""

    start: str = "preload"
    preload: float = 0.9
    ramp_time: float = 5.0
    relax_tol: float = 1.0e-6
    relax_max_iter: int = 3000
    multigrid: bool = True
    phi_tol: float = 1.0e-5
    seed_max_cycles: int = 60


@dataclass
class SolverConfig:
    """How the step runs (torchfrac.kernels.fast.make_advance): ``compile`` auto | true | false, the CPU fast
    path ``cpu_kernel`` fused (the C++ kernel of torchfrac.kernels.cpu_kernel) | inductor (torch.compile), and
    the CUDA fast path ``cuda_kernel`` staged (nine compiled Triton stages) | fused (one Triton kernel
    per step, torchfrac.kernels.triton_kernel). ``threads``: torch CPU threads of the run (null: torch's default
for a run alone, a share of the CPUs for a job of a parallel sweep, torchfrac.jobs)."""

    compile: str = "auto"
    cpu_kernel: str = "fused"
    cuda_kernel: str = "staged"
    threads: int | None = None


@dataclass
class OutputConfig:
    interval: float = 1.0
    path: str | None = None
    plot: bool = True
    snapshot_times: list[float] = field(default_factory=list)
    snapshot_interval: float | None = None
    progress: bool = True
    summary: bool = True
    checkpoint_interval: float | None = 25.0
    checkpoint_wall_interval: float | None = 600.0
    checkpoint_keep_interval: float | None = None
    max_bytes: float | None = 2.0e10


@dataclass
class KickConfig:
    """A sideways kick of the crack path on resume (issue 43's stability question for a straight crack): with
    ``offset`` (xi) non-zero, a run resumed from a checkpoint at ``at`` tau starts with the fields around each
    member's tip moved sideways by ``offset`` (:func:`torchfrac.geometry.perturb.kink`: the path bends to it over
    ``behind`` xi behind the tip, the process zone ``ahead`` xi goes along). A later resume of the kicked run
    (its own checkpoints, past ``at``) is not kicked again."""

    offset: float = 0.0
    at: float | None = None
    behind: float = 4.0
    ahead: float = 2.0


@dataclass
class Config:
    """Top-level schema of a torchfrac run."""

    material: MaterialConfig = field(default_factory=MaterialConfig)
    load: LoadConfig = field(default_factory=LoadConfig)
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    time: TimeConfig = field(default_factory=TimeConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    init: InitConfig = field(default_factory=InitConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    diagnostics: DiagnosticsConfig = field(default_factory=DiagnosticsConfig)
    kick: KickConfig = field(default_factory=KickConfig)
    device: str = "auto"
    dtype: str = "float32"
    resume: str | None = None


def register_configs() -> None:
    """Register the schema as ``base_config`` in Hydra's ConfigStore."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="base_config", node=Config)


def to_config(cfg: Any) -> DictConfig:
    """Merge a dict/DictConfig onto the schema; unknown keys and wrong types raise :class:`ConfigError`."""
    base = OmegaConf.structured(Config)
    if cfg is None:
        return base
    try:
        if not isinstance(cfg, DictConfig):
            cfg = OmegaConf.create(cfg)
        return OmegaConf.merge(base, cfg)
    except OmegaConfBaseException as e:
        key = getattr(e, "full_key", None) or _failing_key(base, cfg)
        msg = (getattr(e, "msg", None) or str(e)).splitlines()[0]
        raise ConfigError(f"invalid config at key {key!r}: {msg}") from None
    except (TypeError, ValueError) as e:
        raise ConfigError(f"invalid config: {e}") from None


def _failing_key(base: DictConfig, cfg: DictConfig, prefix: str = "") -> str:
    """The dotted key whose merge onto the schema fails (OmegaConf does not name it when a section is a scalar)."""
    for k in cfg:
        try:
            OmegaConf.merge(base, {k: cfg[k]})
        except OmegaConfBaseException:
            sub_base, sub = OmegaConf.select(base, str(k)), cfg[k]
            if isinstance(sub_base, DictConfig) and isinstance(sub, DictConfig):
                return _failing_key(sub_base, sub, f"{prefix}{k}.")
            return f"{prefix}{k}"
        except (TypeError, ValueError):
            return f"{prefix}{k}"
    return prefix.rstrip(".") or "?"


@dataclass(frozen=True)
class Member:
    """One batch member's parameters."""

    G0_over_Gamma0: float
    ell0_over_xi: float
    beta: float
    seed: int


@dataclass(frozen=True)
class Resolved:
    """A validated run description: the config plus its expanded members."""

    cfg: DictConfig
    members: tuple[Member, ...]


def _fail(key: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"{key}={value!r} is out of range: must be {allowed}")


def _number(key: str, value: Any, lo: float | None = None, hi: float | None = None, *, lo_open: bool = True,
            hi_open: bool = False) -> float:
    """A finite number in the interval (lo, hi] (openness set by lo_open / hi_open); else ConfigError."""
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    allowed = f"a finite number in {'(' if lo_open else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise _fail(key, value, allowed)
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise _fail(key, value, allowed)
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise _fail(key, value, allowed)
    return float(value)


def _choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ConfigError(f"{key}={value!r} is unknown; allowed: {', '.join(allowed)}")
    return value


def _as_list(key: str, value: Any) -> list:
    if isinstance(value, (list, tuple, ListConfig)):
        vals = list(value)
        if not vals:
            raise ConfigError(f"{key}=[] is empty: give a number or a non-empty list")
        return vals
    return [value]


def _validate_scalars(cfg: DictConfig) -> None:
    """Range checks of every non-batch key; raise ConfigError naming key, value and allowed range."""
    m, g, t, o = cfg.material, cfg.geometry, cfg.time, cfg.output
    _choice("material.elasticity", m.elasticity, ("linear", "neo_hookean"))
    _choice("material.mass", m.mass, ("constant", "degraded"))
    _choice("grid.stencil", cfg.grid.stencil, ("conv", "shift"))
    _choice("device", cfg.device, ("auto", "cpu", "cuda"))
    _choice("dtype", cfg.dtype, ("float32", "float64"))
    # YAML / override booleans (true, false) reach the str field as "True" / "False"
    if cfg.solver.compile in ("True", "False"):
        cfg.solver.compile = cfg.solver.compile.lower()
    _choice("solver.compile", cfg.solver.compile, ("auto", "true", "false"))
    _choice("solver.cpu_kernel", cfg.solver.cpu_kernel, ("fused", "inductor"))
    _choice("solver.cuda_kernel", cfg.solver.cuda_kernel, ("staged", "fused"))
    if cfg.solver.threads is not None and not 1 <= cfg.solver.threads <= 4096:
        raise _fail("solver.threads", cfg.solver.threads, "an integer in [1, 4096] or null")
    _number("material.J_min", m.J_min, 0.0, 1.0, hi_open=True)
    if isinstance(m.J_guard, (int, float)) and not isinstance(m.J_guard, bool) and m.J_guard > m.J_min:
        raise ConfigError(f"material.J_guard={m.J_guard} is above material.J_min={m.J_min}: the guard must lie in "
                          "[0, J_min]; lower material.J_guard with material.J_min")
    _number("material.J_guard", m.J_guard, 0.0, m.J_min, lo_open=False)
    _number("material.residual", m.residual, 0.0, 0.1, lo_open=False, hi_open=True)
    dx = _number("grid.dx", cfg.grid.dx, 0.0, 10.0)
    _number("geometry.H", g.H, 0.0, 1.0e6)
    _number("geometry.W", g.W, 0.0, 1.0e6)
    try:
        grid = grid_from_lengths(g.H, g.W, dx)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    ny = grid.ny - 1
    if ny < MIN_CELLS_ACROSS:
        raise ConfigError(f"geometry.H={g.H} gives {ny} cells of grid.dx={dx} across the strip; at least "
                          f"{MIN_CELLS_ACROSS} are needed (geometry.H >= {MIN_CELLS_ACROSS * dx:.6g})")
    _choice("geometry.kind", g.kind, KINDS)
    _number("geometry.crack_tip", g.crack_tip, 0.0, 1.0, hi_open=True)
    _number("geometry.end_margin", g.end_margin, 0.0, lo_open=False)
    _number("geometry.tip_window", g.tip_window, 0.0, 1.0, hi_open=True)
    if g.kind == "centered":
        _number("geometry.seed_length", g.seed_length, 0.0, g.W, hi_open=True)
        right = 0.5 * (g.W + g.seed_length)
        if right >= g.W - g.end_margin:
            raise ConfigError(
                f"geometry.seed_length={g.seed_length} leaves no room: the centred seed's tips at "
                f"x = {g.W - right:.4g} and {right:.4g} xi are within geometry.end_margin={g.end_margin} of the "
                f"ends of the strip (W = {g.W} xi); lower geometry.seed_length or geometry.end_margin")
    elif g.crack_tip * g.W >= g.W - g.end_margin:
        raise ConfigError(
            f"geometry.end_margin={g.end_margin} leaves no room: the seed tip at x = {g.crack_tip * g.W:.4g} xi is "
            f"already within end_margin of the right edge x = {g.W} xi; lower geometry.end_margin or geometry.crack_tip"
        )
    if g.sponge_width is not None:
        _number("geometry.sponge_width", g.sponge_width, 0.0, 0.5 * g.W, hi_open=True)
    _number("geometry.sponge_strength", g.sponge_strength, 0.0, 1e3, lo_open=False)
    if g.kind == "treadmill" and g.tip_window * g.W >= g.W - g.end_margin:
        raise ConfigError(
            f"geometry.tip_window={g.tip_window} keeps the tip at x = {g.tip_window * g.W:.4g} xi, within "
            f"geometry.end_margin={g.end_margin} of the right edge x = {g.W} xi; lower one of them")
    for key in ("J_half_length", "J_half_height"):
        val = cfg.diagnostics[key]
        if val is not None:
            _number(f"diagnostics.{key}", val, 0.0, 0.5 * max(g.W, g.H))
    dg = cfg.diagnostics
    _number("diagnostics.branch_near", dg.branch_near, 0.0, 1e6, lo_open=False)
    _number("diagnostics.branch_far", dg.branch_far, 0.0, 1e6)
    if dg.branch_far <= dg.branch_near:
        raise _fail("diagnostics.branch_far", dg.branch_far, f"more than diagnostics.branch_near={dg.branch_near}")
    _number("diagnostics.split_samples", dg.split_samples, 1.0, 1e6, lo_open=False)
    _number("diagnostics.energy_warn", dg.energy_warn, 0.0, 1e6)
    _number("diagnostics.energy_diverged", dg.energy_diverged, 0.0, 1e6)
    _number("time.dt", t.dt, 0.0, 10.0)
    _number("time.phi_keep", t.phi_keep, 0.0, 1.0, lo_open=False, hi_open=True)
    _number("time.t_end", t.t_end, 0.0, 1.0e9)
    _number("time.arrest_time", t.arrest_time, 0.0)
    if t.t_end / t.dt > 1e12:
        raise _fail("time.t_end", t.t_end, f"at most 1e12 steps of time.dt={t.dt}")
    _number("noise.amplitude", cfg.noise.amplitude, 0.0, 0.5, lo_open=False)
    _choice("init.start", cfg.init.start, START_MODES)
    _number("init.preload", cfg.init.preload, 0.0, 1.0, lo_open=False, hi_open=True)
    _number("init.ramp_time", cfg.init.ramp_time, 0.0, 1e9, lo_open=False)
    _number("init.relax_tol", cfg.init.relax_tol, 0.0, 1.0)
    _number("init.relax_max_iter", cfg.init.relax_max_iter, 0.0, 1e7, lo_open=False)
    _number("init.phi_tol", cfg.init.phi_tol, 0.0, 1.0)
    _number("init.seed_max_cycles", cfg.init.seed_max_cycles, 0.0, 1e7, lo_open=False)
    _number("output.interval", o.interval, 0.0)
    if o.interval < t.dt:
        raise ConfigError(f"output.interval={o.interval} is below time.dt={t.dt}: must be at least one step")
    for i, ts in enumerate(o.snapshot_times):
        _number(f"output.snapshot_times[{i}]", ts, 0.0, lo_open=False)
    if o.snapshot_interval is not None:
        every = _number("output.snapshot_interval", o.snapshot_interval, 0.0)
        ratio = every / o.interval
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ConfigError(f"output.snapshot_interval={every:g} must be a whole multiple of "
                              f"output.interval={o.interval:g} (snapshots are taken at sampling times)")
    if o.checkpoint_interval is not None:
        _number("output.checkpoint_interval", o.checkpoint_interval, 0.0)
    if o.checkpoint_wall_interval is not None:
        _number("output.checkpoint_wall_interval", o.checkpoint_wall_interval, 0.0)
    if o.checkpoint_keep_interval is not None:
        _number("output.checkpoint_keep_interval", o.checkpoint_keep_interval, 0.0)
    if o.max_bytes is not None:
        _number("output.max_bytes", o.max_bytes, 0.0)
    if cfg.resume is not None and not Path(cfg.resume).exists():
        raise ConfigError(f"resume={cfg.resume!r} does not exist: give a checkpoint file or a run directory")
    k = cfg.kick
    _number("kick.offset", k.offset, -1e3, 1e3, lo_open=False)
    _number("kick.behind", k.behind, 0.0)
    _number("kick.ahead", k.ahead, 0.0)
    if k.offset and (cfg.resume is None or k.at is None):
        raise ConfigError(f"kick.offset={k.offset:g} kicks a running crack on resume: it needs resume= (a "
                          f"checkpoint of the crack) and kick.at (tau, that checkpoint's time); got resume="
                          f"{cfg.resume!r}, kick.at={k.at!r}")


def snapshot_schedule(times: Any, interval: float | None, t_end: float) -> list[float]:
    """Sorted snapshot times (tau) up to ``t_end``: the listed ``times`` and every multiple of ``interval``
    (null: none) from ``interval`` on, each time once."""
    wanted = [float(t) for t in times if float(t) <= t_end + 1e-9]
    if interval:
        wanted += [k * float(interval) for k in range(1, math.floor(t_end / interval + 1e-9) + 1)]
    out: list[float] = []
    for t in sorted(wanted):
        if not out or t - out[-1] > 1e-9:
            out.append(t)
    return out


def resolve(cfg: Any) -> Resolved:
    """Validate a config and expand its members; raise :class:`ConfigError` naming the bad key."""
    cfg = to_config(cfg)
    _validate_scalars(cfg)
    lists = {}
    for key in BATCH_KEYS:
        vals = _as_list(key, OmegaConf.select(cfg, key))
        if key == "noise.seed":
            for v in vals:
                if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < 2**63:
                    raise _fail(key, v, "an integer in [0, 2^63)")
        else:
            vals = [_number(key, v, 0.0, BATCH_MAX[key]) for v in vals]
        lists[key] = vals
    members = tuple(
        Member(G0_over_Gamma0=a, ell0_over_xi=b, beta=c, seed=int(d))
        for a, b, c, d in itertools.product(*(lists[k] for k in BATCH_KEYS))
    )
    return Resolved(cfg=cfg, members=members)


_COMPOSING = threading.RLock()


def compose(overrides: list[str] | None = None, config_name: str = "config",
            return_hydra_config: bool = False) -> DictConfig:
    """Compose the packaged Hydra config with command-line style overrides (no Hydra runtime); with
    ``return_hydra_config`` the ``hydra`` node (launcher, sweeper params) is kept in the result."""
    from hydra import compose as h_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    with _COMPOSING:  # GlobalHydra is process-wide: one composition at a time (threads of a campaign's slots)
        register_configs()
        if GlobalHydra.instance().is_initialized():
            GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = h_compose(config_name=config_name, overrides=list(overrides or []),
                            return_hydra_config=return_hydra_config)
    return cfg


def sweep_jobs(name: str) -> list[list[str]]:
    """The override lists of experiment preset ``name``'s sweep (``hydra.sweeper.params``: the cartesian product
    of its comma lists), ``[[]]`` for a preset without one."""
    cfg = compose([f"experiment={name}"], return_hydra_config=True)
    params = cfg.hydra.sweeper.get("params")
    params = OmegaConf.to_container(params) if params is not None else {}
    jobs: list[list[str]] = [[]]
    for key, values in params.items():
        jobs = [job + [f"{key}={v.strip()}"] for job in jobs for v in str(values).split(",")]
    return jobs
