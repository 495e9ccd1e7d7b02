"""Stability and accuracy of time.dt over a parameter range, one batch per dt.

Every member of the batch (the Cartesian product of ``--ell0`` and ``--G``) starts
from the same relaxed state for every dt: the initial state is relaxed once and
saved as a checkpoint, and each dt resumes from it (``resume`` may change
``time.*``). Each run goes to the end of the strip (or ``time.t_end``). The
script prints, per member and dt, the final status (diverged members with
their time), the distance run and the largest deviation of v(d) from the
smallest dt's run, and writes the table as markdown.

    python scripts/studies/dt_scan.py --dts 0.01,0.0075,0.005,0.0025 --ell0 0.15,0.29,1.45,2.9 --G 2,4,6 \
        [--override geometry.H=40.11 ...] [--table docs/dt_scan.md] [--plot docs/dt_scan.png] [--work DIR]
    python scripts/studies/dt_scan.py --reuse --work DIR --dts ... --interval ... --plot ...   # table/plot of saved runs
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr
from dt_study import parse_dts, v_of_d  # the sibling script (its directory is on sys.path when run)

import torchfrac
from torchfrac.simulation import DIVERGED, STATUS_NAMES, Simulation


def max_dev(ds, ref, b: int, d_min: float) -> float:
    """Largest |v - v_ref|/v_ref of member ``b`` over d in [d_min, d_end - 0.5] xi (d_end: the reference's)."""
    d_end = float(np.nanmax(ref.d.values[b]))
    if d_end <= d_min + 1:
        return float("nan")
    d_grid = np.linspace(d_min, d_end - 0.5, 200)
    v_ref = v_of_d(ref, d_grid, b)
    return float(np.nanmax(np.abs(v_of_d(ds, d_grid, b) - v_ref) / np.abs(v_ref)))


def table(runs: dict, d_min: float) -> str:
    """Markdown table: per member, each dt's status and max dv/v against the smallest dt."""
    dts = sorted(runs, reverse=True)
    ref = runs[dts[-1]]
    lines = ["| ell0/xi | G0/Gamma0 | eps_yy | " + " | ".join(f"dt = {dt:g}" for dt in dts[:-1])
             + f" | dt = {dts[-1]:g} (reference) |",
             "|---|---|---|" + "---|" * len(dts)]
    for b in range(ref.sizes["member"]):
        cells = []
        for dt in dts:
            ds = runs[dt]
            if int(ds.final_status.values[b]) == DIVERGED:
                cells.append(f"diverged at t = {float(ds.diverged_time.values[b]):.1f}")
                continue
            stat = STATUS_NAMES[int(ds.final_status.values[b])]
            if dt == dts[-1]:
                cells.append(f"{stat}, d = {float(np.nanmax(ds.d.values[b])):.1f}, "
                             f"v_end = {float(ds.v.values[b][-1]):.3f}")
                continue
            cells.append(f"{stat}, max dv/v {max_dev(ds, ref, b, d_min):.2%}")
        lines.append(f"| {float(ref.ell0_over_xi[b]):g} | {float(ref.G0_over_Gamma0[b]):g} | "
                     f"{float(ref.eps_yy[b]):.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(runs: dict, d_min: float, path: Path, tol: float = 0.005) -> None:
    """Max dv/v against dt per member (log-log, diverged members left out); dv/v against d of the worst member."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dts = sorted(runs, reverse=True)
    ref = runs[dts[-1]]
    n = ref.sizes["member"]
    dev = np.array([[max_dev(runs[dt], ref, b, d_min) if int(runs[dt].final_status.values[b]) != DIVERGED
                     else np.nan for dt in dts[:-1]] for b in range(n)])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    ells = sorted({float(x) for x in ref.ell0_over_xi.values})
    marks = dict(zip(sorted({float(x) for x in ref.G0_over_Gamma0.values}), "osD^v"))
    for b in range(n):
        ell, G = float(ref.ell0_over_xi[b]), float(ref.G0_over_Gamma0[b])
        ax.loglog(dts[:-1], np.maximum(dev[b], 1e-6), marker=marks[G], color=f"C{ells.index(ell)}", lw=0.8,
                  label=f"ell0/xi {ell:g}, G0/Gamma0 {G:g}")
    ax.axhline(tol, color="k", ls="--", lw=0.8)
    ax.set_xlabel("dt (tau)")
    ax.set_ylabel(f"max |v - v_ref| / v_ref, d >= {d_min:g} xi")
    ax.set_title(f"against dt = {dts[-1]:g} tau")
    ax.legend(fontsize=6, ncol=2)
    worst = int(np.nanargmax(np.nanmax(dev, axis=1))) if np.isfinite(dev).any() else 0
    d_end = float(np.nanmax(ref.d.values[worst]))
    d_grid = np.linspace(d_min, d_end - 0.5, 400)
    v_ref = v_of_d(ref, d_grid, worst)
    for k, dt in enumerate(dts[:-1]):
        bx.plot(d_grid, 100 * (v_of_d(runs[dt], d_grid, worst) / v_ref - 1), lw=0.9, color=f"C{k}",
                label=f"dt = {dt:g}")
    bx.axhline(100 * tol, color="k", ls="--", lw=0.8)
    bx.axhline(-100 * tol, color="k", ls="--", lw=0.8)
    bx.set_xlabel("d (xi)")
    bx.set_ylabel("(v - v_ref) / v_ref (%)")
    bx.set_title(f"worst member: ell0/xi {float(ref.ell0_over_xi[worst]):g}, "
                 f"G0/Gamma0 {float(ref.G0_over_Gamma0[worst]):g}")
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_scan(args, dts: list[float], work: Path) -> dict:
    """Relax once, then one run per dt from the relaxed checkpoint; ``{dt: Dataset}``."""
    common = ["noise=quenched", f"material.ell0_over_xi=[{args.ell0}]", f"load.G0_over_Gamma0=[{args.G}]",
              f"output.interval={args.interval}", "output.progress=false", "output.plot=false",
              "output.summary=false", "output.checkpoint_interval=null", *args.override]
    t0 = time.perf_counter()
    sim0 = Simulation.from_config(torchfrac.compose([*common, f"time.dt={dts[-1]}", "time.t_end=1",
                                                     f"output.path={work / 'init' / 'run.nc'}"]))
    ck = sim0.save_checkpoint(work / "init" / "checkpoint.pt")
    print(f"relaxed {len(sim0.members)} members in {time.perf_counter() - t0:.0f} s "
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
    return runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dts", default="0.01,0.0075,0.005,0.0025")
    ap.add_argument("--ell0", default="0.15,0.29,1.45,2.9", help="ell_0/xi values (material.ell0_over_xi)")
    ap.add_argument("--G", default="2,4,6", help="G0/Gamma0 values (load.G0_over_Gamma0)")
    ap.add_argument("--override", action="append", default=[], help="Hydra-style key=value (repeatable)")
    ap.add_argument("--interval", type=float, default=0.75, help="output interval (tau), a whole number of every dt")
    ap.add_argument("--d-min", type=float, default=3.0, help="compare v(d) from this d (xi): skips the release")
    ap.add_argument("--table", default=None, help="write the markdown table here")
    ap.add_argument("--plot", default=None, help="write the plot (PNG) here")
    ap.add_argument("--work", default=None, help="directory for the runs (default: a new temporary one)")
    ap.add_argument("--reuse", action="store_true",
                    help="do not run: read the dt<dt>/run.nc files of an earlier scan's --work directory")
    args = ap.parse_args(argv)
    dts = parse_dts(ap, args.dts, args.interval)
    t0 = time.perf_counter()
    if args.reuse:
        if not args.work:
            ap.error("--reuse needs --work DIR")
        runs = {dt: xr.open_dataset(Path(args.work) / f"dt{dt:g}" / "run.nc") for dt in dts}
    else:
        work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="dt_scan_"))
        print(f"runs in {work}", flush=True)
        runs = run_scan(args, dts, work)
    text = table(runs, args.d_min)
    print("\n" + text)
    ref = runs[dts[-1]]
    head = (f"Strip H = {float(ref.attrs['H']):.2f} xi, W = {float(ref.attrs['W']):.2f} xi "
            f"({int(ref.attrs['ny'])} x {int(ref.attrs['nx'])} nodes), beta = {float(ref.beta[0]):g}, "
            f"output interval {args.interval:g} tau, noise quenched, overrides: {' '.join(args.override) or 'none'}"
            + ("" if args.reuse else f"; total {time.perf_counter() - t0:.0f} s") + ".")
    print(head)
    if args.table:
        Path(args.table).write_text(head + "\n\n" + text + "\n")
        print(f"wrote {args.table}")
    if args.plot:
        plot(runs, args.d_min, Path(args.plot))
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
