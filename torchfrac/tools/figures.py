"""The paper's figures (2a, 2c, 2d, 3, 4a, S2, S4) and the regime map from run datasets, as PNG.

    torchfrac figures outputs/2026-12-16/10-00-00/run.nc -o figures
    torchfrac figures sweep.nc centred/run.nc multirun/*/run.nc -o figures

Each argument is a NetCDF file of a run (run.nc, or the run.partial.nc of a run in progress), a merged sweep
(torchfrac collect) or a run of a sweep; runs at different H go to different panels. Every figure the data allow is written to OUT_DIR (fig2c.png, fig2d.png,
fig3.png, fig4a.png, figS4.png, figS2.png, fig2a.png, regime_map.png); the others are listed with what they
lack. Datasets without the oscillation and regime variables get them from torchfrac.analysis.analyse_run.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

from torchfrac.output.collect import StreamError, open_run
from torchfrac.output.figures import draw_figures


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac figures", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("datasets", nargs="+", type=Path, help="NetCDF files (run.nc, merged sweeps)")
    ap.add_argument(
        "-o", "--out-dir", type=Path, default=Path("figures"), help="directory of the PNGs (default: figures)"
    )
    a = ap.parse_args(argv)
    missing = [p for p in a.datasets if not p.is_file()]
    if missing:
        print(f"figures: no such file: {', '.join(map(str, missing))}", file=sys.stderr)
        return 2
    skipped: dict[str, str] = {}
    with ExitStack() as stack:
        try:
            datasets = {str(p): stack.enter_context(open_run(p, load=False)) for p in a.datasets}
        except StreamError as e:
            print(f"figures: {e}", file=sys.stderr)
            return 2
        written = draw_figures(datasets, a.out_dir, skipped)
    for path in written:
        print(f"wrote {path}")
    for name, reason in skipped.items():
        print(f"skipped {name}: {reason}")
    return 0 if written else 1
