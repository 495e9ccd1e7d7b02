"""Redraw the PNG and print the summary table of an existing run: python scripts/replot.py run.nc [out.png]."""

import sys
from pathlib import Path

import xarray as xr

from torchfrac.output import plot_run, summary_table


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    path = Path(argv[0])
    ds = xr.open_dataset(path)
    out = Path(argv[1]) if len(argv) > 1 else path.with_suffix(".png")
    print(summary_table(ds))
    print(f"wrote {plot_run(ds, out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
