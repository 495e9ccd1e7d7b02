"""How often each regime occurs in a noise-seed ensemble (one batch, or solo runs merged along member).

    torchfrac ensemble outputs/2026-12-17/05-00-00 [more runs ...] [--over seed] [--t1 1800] [-o ens.nc]

Each argument is a run file, a run directory or a multirun directory (merged as ``torchfrac collect`` does:
same grid and time step). With ``--t1`` every member is judged on t <= t1 tau (regimes recomputed), so that runs
of different length are compared on one window. Prints one row per group of members that differ only in
``--over`` (torchfrac.analysis.ensemble): the group's parameters, its size, and per regime that occurs the count,
the fraction with its Wilson interval (z = 1) and the mean time (tau), path length (xi) and speed (c_s) where it
was decided; ``-o`` writes the ensemble Dataset (NetCDF).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import xarray as xr

from torchfrac.analysis import REGIMES, analyse_until, ensemble
from torchfrac.output.collect import MergeError, StreamError, load_runs
from torchfrac.output.netcdf import write_netcdf


def rows(ens: xr.Dataset) -> list[str]:
    """The printed table: one line per group and regime that occurs."""
    keys = [n for n, c in ens.coords.items() if c.dims == ("group",) and n != "group"]
    out = [" | ".join([*keys, "n", "regime", "count", "fraction [68 %]", "t [tau]", "d [xi]", "v [c_s]"])]
    for g in range(ens.sizes["group"]):
        e = ens.isel(group=g)
        params = [f"{e[k].item():g}" if isinstance(e[k].item(), float) else str(e[k].item()) for k in keys]
        for name in REGIMES:
            r = e.sel(regime=name)
            if int(r["count"]) == 0:
                continue
            spread = [
                f"{float(r[f'{q}_mean']):.{p}f}"
                + ("" if np.isnan(float(r[f"{q}_std"])) else f" +- {float(r[f'{q}_std']):.{p}f}")
                for q, p in (("time", 0), ("d", 1), ("v", 3))
            ]
            frac = f"{float(r.fraction):.2f} [{float(r.fraction_low):.2f}, {float(r.fraction_high):.2f}]"
            out.append(" | ".join([*params, str(int(e.n_members)), name, str(int(r["count"])), frac, *spread]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac ensemble", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("paths", nargs="+", help="run.nc files, run directories or multirun directories")
    ap.add_argument("--over", default="seed", help="the member coordinate the ensemble runs over (default seed)")
    ap.add_argument("--t1", type=float, default=None, help="judge every member on t <= T1 tau")
    ap.add_argument("-o", "--output", default=None, help="write the ensemble Dataset to this NetCDF file")
    a = ap.parse_args(argv)
    try:
        ds = load_runs(a.paths, merge_single=False)
    except (MergeError, StreamError) as e:
        print(f"ensemble: {e}", file=sys.stderr)
        return 2
    if a.t1 is not None:
        ds = analyse_until(ds, a.t1)
    try:
        ens = ensemble(ds, over=a.over)
    except ValueError as e:
        print(f"ensemble: {e}", file=sys.stderr)
        return 2
    window = f"t <= {a.t1:g} tau" if a.t1 is not None else "each run's own length"
    print(f"{ds.sizes['member']} members, {ens.sizes['group']} group(s) over {a.over}, judged on {window}")
    print("\n".join(rows(ens)))
    if a.output:
        write_netcdf(ens, a.output)
        print(f"wrote {a.output}")
    return 0
