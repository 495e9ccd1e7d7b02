"""The Hydra app ``torchfrac-run`` (also ``python -m torchfrac``): a thin shell over Simulation."""

from __future__ import annotations

import json
import logging
import os
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from torchfrac.config import CONF_DIR, register_configs, resolve
from torchfrac.errors import ConfigError, StartInterrupted
from torchfrac.jobs import configure_job

log = logging.getLogger("torchfrac")


def _run(cfg: DictConfig, out_dir: Path, status: dict, multirun: bool = False, launcher: dict | None = None,
         job_num: int = 0) -> int:
    from torchfrac.output import summary_table
    from torchfrac.simulation import DIVERGED, STATUS_NAMES, Simulation

    if cfg.output.path is None:
        with open_dict(cfg):
            cfg.output.path = str(out_dir / "run.nc")
    elif multirun and not Path(cfg.output.path).is_absolute():  # jobs must not share one file
        cfg.output.path = str(out_dir / cfg.output.path)
    if multirun or cfg.solver.threads is not None:
        resolve(cfg)  # solver.threads checked before it is used
        log.info("job %s: %s", out_dir.name, configure_job(cfg.solver.threads, launcher, job_num, cfg.device))
    sim = Simulation.from_config(cfg)
    status.update(run_status="running", output=cfg.output.path)
    g = sim.grid
    log.info("grid %d x %d nodes (dx = %g xi, H = %g xi, W = %g xi), %d member(s), dt = %g tau "
             "(limits: elastic %.3g, compressed %.3g, phi %.3g; advisory: wake %.3g), device %s, %s", g.nx, g.ny,
             g.dx, g.H, g.W, len(sim.members), sim.dt, sim.limits["elastic"], sim.limits["compressed"],
             sim.limits["phi"], sim.wake_limit, sim.device, cfg.dtype)
    log.info("eps_yy per member: %s (%%)", ", ".join(f"{100 * e:.3f}" for e in sim.eps))
    if cfg.init.start != "released" and not cfg.resume:
        info = sim.relax_info
        if cfg.init.start == "preload":
            log.info("preload: seed crack at rest with u and phi at G0/Gamma0 = %s (%d relaxations, %d V-cycles, "
                     "residual %.2g), then stretched to the load", ", ".join(f"{g:.3g}" for g in info["preload"]),
                     info["outer"], info["cycles"], info["residual"])
        else:
            log.info("relaxed to static equilibrium in %d iterations (residual %.2g)", info["iterations"],
                     info["residual"])
    try:
        ds = sim.run()
    finally:
        status.update(run_status=sim.run_status, t=sim.t, step=sim.step,
                      member_status=[STATUS_NAMES[int(x)] for x in sim.status], wall_s=round(sim.wall_time, 1),
                      cpu_steal=None if sim.cpu_steal is None else round(sim.cpu_steal, 4))
    done = sim.step - sim.run_start_step
    steal = "" if sim.cpu_steal is None else f", hypervisor steal {100 * sim.cpu_steal:.0f} % of the CPU time"
    log.info("%d steps (%d in this process), %.1f s wall, %.3g cell-updates/s%s", sim.step, done, sim.wall_time,
             done * g.n_cells * len(sim.members) / max(sim.wall_time, 1e-9), steal)
    if cfg.output.summary:
        print(summary_table(ds))
    if sim.run_status.startswith("interrupted"):
        return 130 if "SIGINT" in sim.run_status else 143
    if (ds["final_status"].values == DIVERGED).all():
        log.error("every member diverged")
        status["run_status"] = "diverged"
        return 1
    return 0


def _write_status(out_dir: Path, status: dict) -> None:
    """``status.json`` in the job's output directory: what became of the run (read by sweep mergers)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / ".status.json.tmp"
    tmp.write_text(json.dumps(status, indent=2, default=str) + "\n")
    os.replace(tmp, out_dir / "status.json")


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def _app(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    multirun = hc.mode == RunMode.MULTIRUN
    status: dict = {"run_status": "starting", "overrides": list(hc.overrides.task)}
    code = 0
    try:
        launcher = OmegaConf.to_container(hc.launcher, resolve=False) if multirun else None
        code = _run(cfg, out_dir, status, multirun, launcher, hc.job.num if multirun else 0)
    except ConfigError as e:
        log.error("%s", e)
        status.update(run_status="invalid config" if status["run_status"] == "starting" else "failed", error=str(e))
        code = 2
    except StartInterrupted as e:
        log.warning("%s", e)
        status.update(run_status=f"interrupted by {e.signal_name} during the start's relaxation", start=str(e.path))
        code = 130 if e.signal_name == "SIGINT" else 143
    except KeyboardInterrupt:
        status.update(run_status="interrupted (second signal: stopped at once)")
        code = 130
    except Exception as e:
        status.update(run_status=f"failed: {type(e).__name__}", error=str(e), traceback=traceback.format_exc())
        if not multirun:
            _write_status(out_dir, status)
            raise
        log.exception("job %s failed; the sweep goes on", out_dir)
        code = 1
    status["exit_code"] = code
    _write_status(out_dir, status)
    if code and multirun:
        log.error("job %s ended with status %r (exit code %d); the sweep goes on", out_dir, status["run_status"], code)
    elif code:
        sys.exit(code)


def main() -> None:
    """Console-script entry point."""
    _app()
