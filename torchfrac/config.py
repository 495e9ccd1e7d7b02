"""Configuration: dataclass schemas (registered in Hydra's ConfigStore) and validation.

The schemas make a wrong type or an unknown key fail at composition time;
:func:`resolve` then checks ranges and expands list-valued keys into batch
members (Cartesian product), before any work starts. Only this module and
``cli.py`` know Hydra; the solver never sees a DictConfig.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"

# Keys whose value may be a list: each list adds a batch axis (Cartesian product).
BATCH_KEYS = ("load.G0_over_Gamma0", "material.ell0_over_xi", "material.beta", "noise.seed")


@dataclass
class MaterialConfig:
    """Material law and its parameters (paper symbols in docs/README)."""

    elasticity: str = "neo_hookean"
    mass: str = "degraded"
    ell0_over_xi: Any = 0.29
    beta: Any = 0.28
    J_min: float = 0.2
    J_guard: float = 0.1
    residual: float = 1.0e-6


@dataclass
class LoadConfig:
    G0_over_Gamma0: Any = 2.6


@dataclass
class GeometryConfig:
    H: float = 20.37
    W: float = 39.9
    crack_tip: float = 0.3
    end_margin: float = 6.0


@dataclass
class GridConfig:
    dx: float = 0.21
    stencil: str = "conv"


@dataclass
class TimeConfig:
    dt: float = 0.005
    t_end: float = 200.0
    arrest_time: float = 40.0


@dataclass
class NoiseConfig:
    amplitude: float = 0.0
    seed: Any = 0


@dataclass
class InitConfig:
    relax: bool = True
    relax_tol: float = 1.0e-4
    relax_max_iter: int = 3000


@dataclass
class SolverConfig:
    """How the step runs: ``compile`` auto | true | false (torchfrac.fast.make_advance)."""

    compile: str = "auto"


@dataclass
class OutputConfig:
    interval: float = 1.0
    path: str | None = None
    plot: bool = True
    snapshot_times: list[float] = field(default_factory=list)
    progress: bool = True
    summary: bool = True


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
    device: str = "auto"
    dtype: str = "float32"


def register_configs() -> None:
    """Register the schema as ``base_config`` in Hydra's ConfigStore."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="base_config", node=Config)


def to_config(cfg: Any) -> DictConfig:
    """Merge a dict/DictConfig onto the schema (unknown keys and wrong types raise)."""
    base = OmegaConf.structured(Config)
    if cfg is None:
        return base
    if not isinstance(cfg, DictConfig):
        cfg = OmegaConf.create(cfg)
    return OmegaConf.merge(base, cfg)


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


def _positive(key: str, value: Any, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        rng = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{key}={value!r} is out of range: must be a finite number {rng}")
    return float(value)


def _as_list(key: str, value: Any) -> list:
    if isinstance(value, (list, tuple, ListConfig)):
        vals = list(value)
        if not vals:
            raise ValueError(f"{key}=[] is empty: give a number or a non-empty list")
        return vals
    return [value]


def resolve(cfg: Any) -> Resolved:
    """Validate a config and expand its members; raise ValueError naming the bad key."""
    cfg = to_config(cfg)
    m, g = cfg.material, cfg.geometry
    if m.elasticity not in ("neo_hookean", "linear"):
        raise ValueError(f"material.elasticity={m.elasticity!r} is unknown; allowed: linear, neo_hookean")
    if m.mass not in ("degraded", "constant"):
        raise ValueError(f"material.mass={m.mass!r} is unknown; allowed: constant, degraded")
    if cfg.grid.stencil not in ("conv", "shift"):
        raise ValueError(f"grid.stencil={cfg.grid.stencil!r} is unknown; allowed: conv, shift")
    if cfg.device not in ("auto", "cpu", "cuda"):
        raise ValueError(f"device={cfg.device!r} is unknown; allowed: auto, cpu, cuda")
    # YAML / override booleans (true, false) reach the str field as "True" / "False"
    comp = cfg.solver.compile
    if isinstance(comp, str) and comp in ("True", "False"):
        cfg.solver.compile = comp = comp.lower()
    if comp not in ("auto", "true", "false"):
        raise ValueError(f"solver.compile={comp!r} is unknown; allowed: auto, true, false")
    if cfg.dtype not in ("float32", "float64"):
        raise ValueError(f"dtype={cfg.dtype!r} is unknown; allowed: float32, float64")
    for key in ("geometry.H", "geometry.W", "grid.dx", "time.dt", "time.t_end", "time.arrest_time",
                "output.interval", "material.J_min"):
        _positive(key, OmegaConf.select(cfg, key))
    _positive("material.residual", m.residual, allow_zero=True)
    if m.residual >= 0.1:
        raise ValueError(f"material.residual={m.residual!r} is out of range: must be in [0, 0.1)")
    _positive("noise.amplitude", cfg.noise.amplitude, allow_zero=True)
    _positive("geometry.end_margin", g.end_margin, allow_zero=True)
    if not 0.0 < g.crack_tip < 1.0:
        raise ValueError(f"geometry.crack_tip={g.crack_tip!r} is out of range: must be in (0, 1) (fraction of W)")
    if g.crack_tip * g.W >= g.W - g.end_margin:
        raise ValueError(
            f"geometry.end_margin={g.end_margin} leaves no room: the seed tip at x = {g.crack_tip * g.W:.4g} xi is "
            f"already within end_margin of the right edge x = {g.W} xi; lower geometry.end_margin or geometry.crack_tip"
        )
    if m.J_min >= 1.0:
        raise ValueError(f"material.J_min={m.J_min!r} is out of range: must be in (0, 1)")
    _positive("material.J_guard", m.J_guard, allow_zero=True)
    if m.J_guard > m.J_min:
        raise ValueError(f"material.J_guard={m.J_guard!r} is out of range: must be in [0, material.J_min={m.J_min}]")
    if cfg.noise.amplitude > 0.5:
        raise ValueError(f"noise.amplitude={cfg.noise.amplitude!r} is out of range: must be in [0, 0.5]")
    if cfg.output.interval < cfg.time.dt:
        raise ValueError(f"output.interval={cfg.output.interval} is below time.dt={cfg.time.dt}")
    lists = {}
    for key in BATCH_KEYS:
        vals = _as_list(key, OmegaConf.select(cfg, key))
        if key == "noise.seed":
            for v in vals:
                if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                    raise ValueError(f"{key}={v!r} is out of range: must be a non-negative integer")
        else:
            vals = [_positive(key, v) for v in vals]
        lists[key] = vals
    members = tuple(
        Member(G0_over_Gamma0=a, ell0_over_xi=b, beta=c, seed=int(d))
        for a, b, c, d in itertools.product(*(lists[k] for k in BATCH_KEYS))
    )
    return Resolved(cfg=cfg, members=members)


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose the packaged Hydra config with command-line style overrides (no Hydra runtime)."""
    from hydra import compose as h_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = h_compose(config_name=config_name, overrides=list(overrides or []))
    return cfg
