"""Compare one member across runs (a numerics check: dt, breaking-rate limit, grid): path, speed, energy error.

    torchfrac compare base=outputs/explore/H40n2:1 dt4=outputs/explore/f2dt4 -o compare.png \
        [--t0 600] [--t1 1350]

Each argument is ``LABEL=PATH[:MEMBER]`` (PATH a run.nc, a run.partial.nc or a run directory, MEMBER the batch
index, default 0).
Prints, per run, the regime (torchfrac.analysis over the common time range, so that every run is judged on the
same stretch), the split or onset time, distance (xi) and speed (c_s), the mean v (c_s) and max |tip_y| (xi) over
[t0, t1] tau, and the largest |energy_error|; draws tip_y, v and energy_error against t (tau) for all runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from torchfrac.analysis import oscillations, regime
from torchfrac.derived import energy_balance, energy_error
from torchfrac.output.collect import StreamError, open_run, run_file


def parse_run(arg: str) -> tuple[str, Path, int]:
    """``LABEL=PATH[:MEMBER]`` -> (label, run.nc path, member)."""
    if "=" not in arg:
        raise ValueError(f"{arg!r}: give LABEL=PATH[:MEMBER]")
    label, rest = arg.split("=", 1)
    path, member = rest.rsplit(":", 1) if ":" in rest and rest.rsplit(":", 1)[1].isdigit() else (rest, "0")
    p = Path(path)
    return label, ((run_file(p) or p / "run.nc") if p.is_dir() else p), int(member)


def member_series(ds: xr.Dataset, member: int) -> xr.Dataset:
    """One member as a batch of one, with its energy_error (recomputed for runs that predate the series)."""
    one = ds.isel(member=[member])
    if "energy_error" not in one:
        E = energy_balance(one.total_energy.values, one.ramp_work.values, one.treadmill_energy.values)
        one["energy_error"] = (one.total_energy.dims, energy_error(E, E[..., :1]))
    return one


def summary(label: str, one: xr.Dataset, t0: float, t1: float) -> str:
    """One table row: the regime and where it was decided, mean v and max |y| over [t0, t1], max |energy error|."""
    osc = oscillations(one)
    reg = regime(one, osc)
    name = reg.regime_name.values[0]
    name = name.decode() if isinstance(name, bytes) else str(name)
    win = one.sel(time=slice(t0, t1))
    v = float(win.v.mean()) if win.time.size else float("nan")
    y = float(np.abs(win.tip_y).max()) if win.time.size else float("nan")
    err = float(np.nanmax(np.abs(one.energy_error.values)))
    return (
        f"| {label} | {name} | {float(reg.regime_time[0]):.0f} | {float(reg.regime_d[0]):.1f} | "
        f"{float(reg.regime_v[0]):.3f} | {v:.4f} | {y:.3f} | {100 * err:.2f} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac compare", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("runs", nargs="+", help="LABEL=PATH[:MEMBER]")
    ap.add_argument("-o", "--output", type=Path, default=None, help="PNG of y, v, energy error against t")
    ap.add_argument("--t0", type=float, default=0.0, help="start (tau) of the window of mean v and max |y|")
    ap.add_argument(
        "--t1",
        type=float,
        default=None,
        help="end (tau) of that window and of the analysis (default: the end of the shortest run)",
    )
    a = ap.parse_args(argv)
    try:
        runs = [parse_run(r) for r in a.runs]
    except ValueError as e:
        print(f"compare: {e}", file=sys.stderr)
        return 2
    try:
        members = [(label, member_series(open_run(p), m)) for label, p, m in runs]
    except StreamError as e:
        print(f"compare: {e}", file=sys.stderr)
        return 2
    t1 = a.t1 if a.t1 is not None else min(float(one.time[-1]) for _, one in members)
    members = [(label, one.sel(time=slice(None, t1))) for label, one in members]
    print(f"regime over t <= {t1:g} tau; mean v and max |tip_y| over t = {a.t0:g}-{t1:g} tau")
    print(
        "| run | regime | decided at t [tau] | d [xi] | v [c_s] | mean v [c_s] | max \\|tip_y\\| [xi] "
        "| max \\|energy error\\| [%] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, one in members:
        print(summary(label, one, a.t0, t1))
    if a.output is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        members = [(label, one.sel(time=slice(a.t0, t1))) for label, one in members]  # autoscale on the window
        for label, one in members:
            t = one.time.values
            axes[0].plot(t, one.tip_y.values[0], label=label, lw=1)
            axes[1].plot(t, one.v.values[0], lw=1)
            axes[2].plot(t, 100 * one.energy_error.values[0], lw=1)
        axes[0].set_ylabel("tip y [xi]")
        v_all = np.concatenate([one.v.values[0] for _, one in members])
        lo, hi = np.nanpercentile(v_all, [1, 99])  # a tracker jump at a split must not squash the panel
        axes[1].set_ylim(lo - 0.05, hi + 0.05)
        axes[1].set_ylabel("v [c_s]")
        axes[2].set_ylabel("energy error [%]")
        axes[2].set_xlabel("t [tau]")
        axes[0].legend()
        for ax in axes:
            ax.set_xlim(a.t0, t1)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(a.output, dpi=120)
        print(f"wrote {a.output}")
    return 0
