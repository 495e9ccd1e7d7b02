"""What each experiment preset costs on this machine: a short timed run of every job, extrapolated to its t_end.

    python scripts/benchmarks/preset_costs.py                          # every *_small preset, all cores
    python scripts/benchmarks/preset_costs.py fig3b_small figS2_small --threads 1 --probe 20
    python scripts/benchmarks/preset_costs.py fig2_small --override time.dt=0.0025   # an override on every job

For each preset, and for each job of its sweep (``hydra.sweeper.params``, comma lists), the script builds the
run as ``torchfrac-run experiment=NAME`` would (the in-process start memo off, so the static relaxation is
paid as on a fresh machine), runs it to ``--warm`` tau (the load ramp and the first samples), then times
``--probe`` tau more, and predicts the whole job's wall time as

    start + warm + (t_end - t_warm - t_probe) / t_probe * probe

with start the construction (relaxation), warm and probe the two timed segments. It prints a Markdown table
(members, nodes per member, dt, steps, start, s per tau, cell-updates/s, the hypervisor's steal during the probe,
predicted minutes per job and for the preset: a sweep's jobs run one after another on these cores). On a shared
VM the steal (progress.StealMeter: CPU time given to other guests) slows the probe by about its share. The
prediction assumes the step's cost stays as it was in the probe; writing the NetCDF at the end and snapshots
are in it only as far as the probe sampled them. A run that stops early (every member arrested or at the end
of its strip) costs less. Nothing is written to disk. This is a benchmark, not a test: run it alone on the
machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import torch

from torchfrac.config import CONF_DIR, compose, resolve, sweep_jobs
from torchfrac.progress import StealMeter
from torchfrac.simulation import Simulation

QUIET = ["output.progress=false", "output.summary=false", "output.path=null", "output.plot=false"]


def time_job(name: str, job: list[str], warm: float, probe: float) -> dict[str, float]:
    """Build and run one job to warm + probe tau; return its timings and the predicted wall time (s)."""
    cfg = compose([f"experiment={name}", *job, *QUIET])
    t0 = time.perf_counter()
    sim = Simulation(resolve(cfg))
    start = time.perf_counter() - t0
    sim.build_step()  # the fused CPU kernel is built (or loaded) once per machine: not part of a run's cost
    t1 = time.perf_counter()
    sim.run(t_end=warm)
    t_warm, s_warm = sim.t, time.perf_counter() - t1
    steps0, t2, steal = sim.step, time.perf_counter(), StealMeter()
    sim.run(t_end=warm + probe)
    s_probe, t_probe = time.perf_counter() - t2, sim.t - t_warm
    nodes = sim.grid.nx * sim.grid.ny
    members = len(sim.members)
    t_end = float(cfg.time.t_end)
    rate = s_probe / t_probe
    return {"members": members, "nodes": nodes, "dt": sim.dt, "t_end": t_end,
            "steps": round(t_end / sim.dt), "start": start, "s_per_tau": rate,
            "cups": members * nodes * (sim.step - steps0) / s_probe, "steal": steal.fraction(),
            "wall": start + s_warm + max(0.0, t_end - t_warm - t_probe) * rate + s_probe}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("presets", nargs="*", help="preset names (default: every *_small preset)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    ap.add_argument("--warm", type=float, default=6.0, help="tau run before the clock (the ramp, first samples)")
    ap.add_argument("--probe", type=float, default=10.0, help="tau timed")
    ap.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override added to every job (repeatable)")
    args = ap.parse_args(argv)
    os.environ["TORCHFRAC_START_CACHE"] = "0"  # pay each relaxation as a fresh run does
    if args.threads:
        torch.set_num_threads(args.threads)
    names = args.presets or sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("*_small*.yaml"))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), warm {args.warm:g} tau, "
          f"probe {args.probe:g} tau\n")
    print("| preset | job | members x nodes | dt [tau] | t_end [tau] | steps | start [s] | s per tau "
          "| cell-updates/s | steal [%] | job [min] | preset [min] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        jobs = sweep_jobs(name)
        rows = [(job, time_job(name, [*job, *args.override], args.warm, args.probe)) for job in jobs]
        total = sum(r["wall"] for _, r in rows) / 60
        for i, (job, r) in enumerate(rows):
            steal = "-" if r["steal"] is None else f"{100 * r['steal']:.0f}"
            print(f"| {name} | {' '.join(job) or '-'} | {r['members']} x {r['nodes'] / 1e3:.0f}k | {r['dt']:g} "
                  f"| {r['t_end']:g} | {r['steps']} | {r['start']:.0f} | {r['s_per_tau']:.2f} "
                  f"| {r['cups']:.2e} | {steal} "
                  f"| {r['wall'] / 60:.0f} | {f'{total:.0f}' if i == len(rows) - 1 else ''} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
