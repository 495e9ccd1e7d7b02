"""The regime map of a sweep: each member's regime against G0/Gamma0 and ell0/xi, one panel per H.

    torchfrac-run -m +experiment=phase_diagram                    # the sweep (GPU jobs)
    python scripts/phase_diagram.py outputs/multirun/2026-12-16/10-00-00 -o regime_map.png
    python scripts/phase_diagram.py runA runB/run.nc sweep.nc
    python scripts/phase_diagram.py runA runB --until 900 -o regime_map.png

Each argument is a run file, a run directory or a multirun directory (every job's run.nc). The runs are
opened one by one (a sweep over H cannot be merged along member); a table of H, G0/Gamma0, ell0/xi, regime,
regime_v (c_s), regime_d (xi) and wavelength_sat (xi) is printed and the map drawn
(torchfrac.output.figures.figure_regime_map, as scripts/figures.py does).

``--until T`` analyses every run only on its samples at t <= T tau (the regime and the oscillation measures
recomputed by torchfrac.analysis.analyse_run), so that runs of different lengths enter one map on the same
time span.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

import xarray as xr

from torchfrac.analysis import analyse_run
from torchfrac.output.collect import MergeError, find_runs
from torchfrac.output.figures import DPI, MissingData, figure_regime_map, prepare, regime_table


def until(ds: xr.Dataset, t_max: float) -> xr.Dataset:
    """ds analysed on its samples at t <= t_max (tau) only (ds itself when it ends there)."""
    keep = ds["time"].values <= t_max + 1e-9
    if keep.all():
        return ds
    cut = analyse_run(ds.isel(time=keep).load())
    cut.attrs["analysed_until"] = f"{t_max:g} tau"
    return cut


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="+", help="run.nc files, run directories or multirun directories")
    ap.add_argument("-o", "--output", type=Path, default=Path("regime_map.png"), help="PNG of the map "
                    "(default: regime_map.png)")
    ap.add_argument("--until", type=float, default=None, metavar="T",
                    help="analyse every run only to t = T tau (default: each run to its end)")
    a = ap.parse_args(argv)
    try:
        files = find_runs(a.paths)
    except MergeError as e:
        print(f"phase_diagram: {e}", file=sys.stderr)
        return 2
    with ExitStack() as stack:
        opened = {str(f): stack.enter_context(xr.open_dataset(f)) for f in files}
        if a.until is not None:
            opened = {name: until(ds, a.until) for name, ds in opened.items()}
        datasets = prepare(opened)
        try:
            print(regime_table(datasets))
            fig = figure_regime_map(datasets)
        except MissingData as e:
            print(f"phase_diagram: {e}", file=sys.stderr)
            return 1
    a.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.output, dpi=DPI)
    print(f"wrote {a.output}: {len(files)} run(s)" + ("" if a.until is None else f", analysed to t = {a.until:g} tau"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
