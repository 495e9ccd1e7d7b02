"""Merge the run.nc of a sweep (or of several runs) into one file along member.

    torchfrac collect outputs/multirun/2026-12-16/10-00-00 -o sweep.nc
    torchfrac collect runA runB/run.nc -o both.nc

Each argument is a run file, a run directory or a multirun directory (every job's run.nc). Runs must
share grid and time step; config keys that differ between them become member coordinates.
"""

from __future__ import annotations

import argparse
import sys

from torchfrac.output.collect import MergeError, StreamError, collect


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac collect", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("paths", nargs="+", help="run.nc files, run directories or multirun directories")
    ap.add_argument("-o", "--output", required=True, help="merged NetCDF file to write")
    a = ap.parse_args(argv)
    try:
        ds = collect(a.paths, a.output)
    except (MergeError, StreamError) as e:
        print(f"collect: {e}", file=sys.stderr)
        return 2
    swept = ds.attrs["swept_keys"] or "none"
    print(f"wrote {a.output}: {ds.sizes['member']} members from {ds.attrs['merged_runs']} run(s); swept keys: {swept}")
    return 0
