"""Redraw the PNG and print the summary table of a run: torchfrac replot RUN [out.png].

RUN is a run.nc, a run directory, or the run.partial.nc of a run in progress (or of one that stopped before it
wrote run.nc): a run directory without run.nc is read from its stream (torchfrac.output.collect.open_run), and
the PNG then goes to run.partial.png beside it unless out.png is given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torchfrac.output import plot_run, summary_table
from torchfrac.tools._common import open_one


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac replot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("run", help="run.nc, a run directory or a run.partial.nc")
    ap.add_argument("png", nargs="?", type=Path, default=None, help="PNG to write (default: beside the run file)")
    a = ap.parse_args(argv)
    opened = open_one(a.run, "replot")
    if opened is None:
        return 2
    path, ds = opened
    out = a.png or path.with_suffix(".png")
    print(f"{path}: {ds.attrs.get('run_status', '')}")
    print(summary_table(ds))
    print(f"wrote {plot_run(ds, out)}")
    return 0
