"""Redraw the PNG and print the summary table of a run: python scripts/replot.py RUN [out.png].

RUN is a run.nc, a run directory, or the run.partial.nc of a run in progress (or of one that stopped before it
wrote run.nc): a run directory without run.nc is read from its stream (torchfrac.output.collect.open_run), and
the PNG then goes to run.partial.png beside it unless out.png is given.
"""

import sys
from pathlib import Path

from torchfrac.output import plot_run, summary_table
from torchfrac.output.collect import MergeError, StreamError, find_runs, open_run


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    try:
        path = find_runs([argv[0]])[0]
        ds = open_run(path)
    except (MergeError, StreamError) as e:
        print(f"replot: {e}", file=sys.stderr)
        return 2
    out = Path(argv[1]) if len(argv) > 1 else path.with_suffix(".png")
    print(f"{path}: {ds.attrs.get('run_status', '')}")
    print(summary_table(ds))
    print(f"wrote {plot_run(ds, out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
