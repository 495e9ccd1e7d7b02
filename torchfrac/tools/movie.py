"""A movie of a run's strain-energy snapshots in the deformed frame, with time, speed and status.

    torchfrac movie outputs/2026-12-16/10-00-00/run.nc                 # run.mp4 (or run.gif)
    torchfrac movie run.nc -o crack.gif --member 2 --fps 12

Record the frames with output.snapshot_interval (tau) when running: torchfrac-run output.snapshot_interval=2.
.mp4 needs imageio-ffmpeg (pip install 'torchfrac[movie]'); without it the default is a .gif.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import xarray as xr

from torchfrac.output.movie import default_format, write_movie


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac movie", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("run", type=Path, help="run.nc of a run with snapshots")
    ap.add_argument("-o", "--output", type=Path, default=None, help="movie file, .mp4 or .gif (default: beside run)")
    ap.add_argument("--member", type=int, default=0, help="batch member to show (default 0)")
    ap.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    a = ap.parse_args(argv)
    out = a.output or a.run.with_suffix(f".{default_format()}")
    with xr.open_dataset(a.run) as ds:
        try:
            path = write_movie(ds, out, member=a.member, fps=a.fps)
        except (ValueError, RuntimeError) as e:
            print(f"movie: {e}", file=sys.stderr)
            return 2
        print(f"wrote {path}: {ds.sizes['snapshot_time']} frames of member {a.member}")
    return 0
