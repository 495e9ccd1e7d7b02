"""Time-step convergence study: crack speed v(d) against a small-dt reference.

Runs one config (default: the default strip) at several dt, interpolates each
run's v(d) (crack speed in c_s against propagation distance d in xi) onto a
common d grid, and prints the largest relative deviation from the run with the
smallest dt. Writes the table and a plot.

    python scripts/studies/dt_study.py --dts 0.0075,0.005,0.0025,0.00125 [--override key=value ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import torchfrac
from torchfrac.simulation import DIVERGED, Simulation


def v_of_d(ds, d_grid: np.ndarray, b: int = 0) -> np.ndarray:
    """v (c_s) of member b on ``d_grid`` (xi); NaN outside the member's range."""
    d, v = ds.d.values[b], ds.v.values[b]
    ok = np.isfinite(d) & np.isfinite(v)
    d, v = d[ok], v[ok]
    keep = np.concatenate([[True], np.diff(d) > 1e-9]) if d.size else np.zeros(0, bool)
    if keep.sum() < 2:
        return np.full_like(d_grid, np.nan)
    return np.interp(d_grid, d[keep], v[keep], left=np.nan, right=np.nan)


def parse_dts(ap: argparse.ArgumentParser, dts: str, interval: float) -> list[float]:
    """The dt list, largest first; an error unless ``interval`` is a whole number of every dt."""
    out = sorted((float(x) for x in dts.split(",")), reverse=True)
    for dt in out:
        k = interval / dt
        if abs(k - round(k)) > 1e-9 * k:
            ap.error(f"--interval {interval} is not a whole number of dt = {dt}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dts", default="0.0075,0.005,0.0025,0.00125")
    ap.add_argument("--override", action="append", default=[], help="Hydra-style key=value (repeatable)")
    ap.add_argument("--d-min", type=float, default=3.0, help="compare v(d) from this d (xi): skips the release transient")
    ap.add_argument("--d-max", type=float, default=None, help="up to this d (xi); default: the shortest run's end")
    ap.add_argument("--interval", type=float, default=0.75,
                    help="output interval (tau); a whole number of every dt, so that all runs sample v at the same "
                         "times (otherwise the grid-crossing ripple of v, period ~dx/v, is sampled at other phases)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[2] / "docs" / "dt_study.png"))
    args = ap.parse_args(argv)
    dts = parse_dts(ap, args.dts, args.interval)
    runs = {}
    for dt in dts:
        cfg = torchfrac.compose([*args.override, f"time.dt={dt}", f"output.interval={args.interval}",
                                 "output.progress=false", "output.checkpoint_interval=null"])
        t0 = time.perf_counter()
        sim = Simulation.from_config(cfg)
        ds = sim.run()
        if str(ds.attrs.get("run_status", "")).startswith("interrupted"):  # SIGINT/SIGTERM: stop the study
            raise SystemExit(f"stopped: dt = {dt:g} run {ds.attrs['run_status']}")
        runs[dt] = ds
        status = ",".join(str(int(x)) for x in ds.final_status.values)
        print(f"dt = {dt:g} tau: {sim.step} steps, {time.perf_counter() - t0:.1f} s, final status {status}, "
              f"d = {np.nanmax(ds.d.values[0]):.2f} xi", flush=True)
    ref_dt = dts[-1]
    finished = [r for r in runs.values() if int(r.final_status.values[0]) != DIVERGED]
    d_max = args.d_max or min(float(np.nanmax(r.d.values[0])) for r in finished) - 0.5
    d_grid = np.linspace(args.d_min, d_max, 200)
    ref = v_of_d(runs[ref_dt], d_grid)
    print(f"\nv(d) against dt = {ref_dt:g} tau over d in [{args.d_min:g}, {d_max:.2f}] xi:")
    print("| dt (tau) | max abs(v - v_ref) / v_ref | mean | v at d_max (c_s) |")
    print("|---|---|---|---|")
    rows = []
    for dt in dts:
        v = v_of_d(runs[dt], d_grid)
        rel = np.abs(v - ref) / np.abs(ref)
        if int(runs[dt].final_status.values[0]) == DIVERGED:
            print(f"| {dt:g} | diverged at t = {float(runs[dt].diverged_time.values[0]):g} tau | | |")
            continue
        rows.append((dt, float(np.nanmax(rel)), float(np.nanmean(rel)), float(v[-1])))
        print(f"| {dt:g} | {rows[-1][1]:.2%} | {rows[-1][2]:.2%} | {rows[-1][3]:.4f} |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for dt in dts:
        v = v_of_d(runs[dt], d_grid)
        a.plot(d_grid, v, label=f"dt = {dt:g} tau")
        if dt != ref_dt:
            b.plot(d_grid, 100 * (v - ref) / ref, label=f"dt = {dt:g} tau")
    a.set(xlabel="d (xi)", ylabel="v (c_s)", title="crack speed against distance")
    b.axhline(0.5, color="k", lw=0.5, ls="--")
    b.axhline(-0.5, color="k", lw=0.5, ls="--")
    b.set(xlabel="d (xi)", ylabel="(v - v_ref) / v_ref (%)", title=f"against dt = {ref_dt:g} tau")
    a.legend(fontsize=8)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
