"""Stability and accuracy of time.dt over a parameter range, one batch per dt.

Every member of the batch (the Cartesian product of ``--ell0`` and ``--G``) starts
from the same relaxed state for every dt: the initial state is relaxed once and
saved as a checkpoint, and each dt resumes from it (``resume`` may change
``time.*``). Each run goes to the end of the strip (or ``time.t_end``). The
script prints, per member and dt, the final status (diverged members with
their time), the distance run and the largest deviation of v(d) from the
smallest dt's run, and writes the table as markdown.

    python scripts/dt_scan.py --dts 0.01,0.0075,0.005,0.0025 --ell0 0.15,0.29,1.45,2.9 --G 2,4,6 \
        [--override geometry.H=40.11 ...] [--table docs/dt_scan.md]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import torchfrac
from torchfrac.simulation import DIVERGED, STATUS_NAMES, Simulation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dt_study import parse_dts, v_of_d  # the sibling script


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dts", default="0.01,0.0075,0.005,0.0025")
    ap.add_argument("--ell0", default="0.15,0.29,1.45,2.9", help="ell_0/xi values (material.ell0_over_xi)")
    ap.add_argument("--G", default="2,4,6", help="G0/Gamma0 values (load.G0_over_Gamma0)")
    ap.add_argument("--override", action="append", default=[], help="Hydra-style key=value (repeatable)")
    ap.add_argument("--interval", type=float, default=0.75, help="output interval (tau), a whole number of every dt")
    ap.add_argument("--d-min", type=float, default=3.0, help="compare v(d) from this d (xi): skips the release")
    ap.add_argument("--table", default=None, help="write the markdown table here")
    args = ap.parse_args(argv)
    dts = parse_dts(ap, args.dts, args.interval)
    common = ["noise=quenched", f"material.ell0_over_xi=[{args.ell0}]", f"load.G0_over_Gamma0=[{args.G}]",
              f"output.interval={args.interval}", "output.progress=false", "output.plot=false",
              "output.summary=false", "output.checkpoint_interval=null", *args.override]
    work = Path(tempfile.mkdtemp(prefix="dt_scan_"))
    t0 = time.perf_counter()
    sim0 = Simulation.from_config(torchfrac.compose([*common, f"time.dt={dts[-1]}", "time.t_end=1",
                                                     f"output.path={work / 'init' / 'run.nc'}"]))
    ck = sim0.save_checkpoint(work / "init" / "checkpoint.pt")
    members = sim0.members
    eps = sim0.eps
    print(f"relaxed {len(members)} members in {time.perf_counter() - t0:.0f} s "
          f"({sim0.relax_info['iterations']} iterations, residual {sim0.relax_info['residual']:.2g}); "
          f"grid {sim0.grid.ny} x {sim0.grid.nx}", flush=True)
    runs = {}
    for dt in dts:
        t1 = time.perf_counter()
        cfg = torchfrac.compose([*common, f"time.dt={dt}", f"resume={ck}", "time.check_dt=false",
                                 f"output.path={work / f'dt{dt:g}' / 'run.nc'}"])
        sim = Simulation.from_config(cfg)
        ds = sim.run()
        if str(ds.attrs.get("run_status", "")).startswith("interrupted"):  # SIGINT/SIGTERM: stop the study
            raise SystemExit(f"stopped: dt = {dt:g} run {ds.attrs['run_status']}")
        runs[dt] = ds
        st = ", ".join(STATUS_NAMES[int(s)] for s in ds.final_status.values)
        print(f"dt = {dt:g} tau: {sim.step} steps, t = {sim.t:.1f} tau, {time.perf_counter() - t1:.0f} s: {st}",
              flush=True)
    ref = runs[dts[-1]]
    lines = ["| ell0/xi | G0/Gamma0 | eps_yy | " + " | ".join(f"dt = {dt:g}" for dt in dts[:-1])
             + f" | dt = {dts[-1]:g} (reference) |",
             "|---|---|---|" + "---|" * len(dts)]
    for b, mb in enumerate(members):
        d_end = float(np.nanmax(ref.d.values[b]))
        d_grid = np.linspace(args.d_min, d_end - 0.5, 200) if d_end > args.d_min + 1 else np.zeros(0)
        v_ref = v_of_d(ref, d_grid, b)
        cells = []
        for dt in dts:
            ds = runs[dt]
            if int(ds.final_status.values[b]) == DIVERGED:
                cells.append(f"diverged at t = {float(ds.diverged_time.values[b]):.1f}")
                continue
            d_run = float(np.nanmax(ds.d.values[b]))
            stat = STATUS_NAMES[int(ds.final_status.values[b])]
            if dt == dts[-1] or not d_grid.size:
                cells.append(f"{stat}, d = {d_run:.1f}, v_end = {float(ds.v.values[b][-1]):.3f}")
                continue
            rel = np.abs(v_of_d(ds, d_grid, b) - v_ref) / np.abs(v_ref)
            cells.append(f"{stat}, max dv/v {np.nanmax(rel):.2%}")
        lines.append(f"| {mb.ell0_over_xi:g} | {mb.G0_over_Gamma0:g} | {eps[b]:.3f} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print("\n" + table)
    g = sim0.grid
    head = (f"Strip H = {g.H:.2f} xi, W = {g.W:.2f} xi ({g.ny} x {g.nx} nodes), beta = {members[0].beta:g}, "
            f"noise quenched, overrides: {' '.join(args.override) or 'none'}; total {time.perf_counter() - t0:.0f} s.")
    print(head)
    if args.table:
        Path(args.table).write_text(head + "\n\n" + table + "\n")
        print(f"wrote {args.table}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
