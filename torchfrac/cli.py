"""The Hydra app ``torchfrac-run`` (also ``python -m torchfrac``): a thin shell over Simulation."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from torchfrac.config import CONF_DIR, register_configs

log = logging.getLogger("torchfrac")


def _run(cfg: DictConfig) -> int:
    from torchfrac.output import summary_table
    from torchfrac.simulation import DIVERGED, Simulation, save

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.output.path is None:
        with open_dict(cfg):
            cfg.output.path = str(out_dir / "run.nc")
    sim = Simulation.from_config(cfg)
    g = sim.grid
    log.info("grid %d x %d nodes (dx = %g xi, H = %g xi, W = %g xi), %d member(s), dt = %g tau "
             "(limits: elastic %.3g, compressed %.3g, phi %.3g), device %s, %s", g.nx, g.ny, g.dx, g.H, g.W,
             len(sim.members), sim.dt, sim.limits["elastic"], sim.limits["compressed"], sim.limits["phi"], sim.device,
             cfg.dtype)
    log.info("eps_yy per member: %s (%%)", ", ".join(f"{100 * e:.3f}" for e in sim.eps))
    if cfg.init.relax:
        log.info("relaxed to static equilibrium in %d iterations (residual %.2g)",
                 sim.relax_info["iterations"], sim.relax_info["residual"])
    ds = sim.run()
    save(ds, cfg.output.path, cfg.output.plot)
    steps = sim.step
    log.info("%d steps, %.1f s wall, %.3g cell-updates/s", steps, sim.wall_time,
             steps * g.n_cells * len(sim.members) / max(sim.wall_time, 1e-9))
    if cfg.output.summary:
        print(summary_table(ds))
    if (ds["final_status"].values == DIVERGED).all():
        log.error("every member diverged")
        return 1
    return 0


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def _app(cfg: DictConfig) -> None:
    try:
        code = _run(cfg)
    except ValueError as e:
        log.error("%s", e)
        code = 2
    if code:
        sys.exit(code)


def main() -> None:
    """Console-script entry point."""
    _app()
