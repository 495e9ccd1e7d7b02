"""The regime map of a sweep: each member's regime against G0/Gamma0 and ell0/xi, one panel per H.

    torchfrac-run -m +experiment=phase_diagram                    # the sweep (GPU jobs)
    torchfrac phase-diagram outputs/multirun/2026-12-16/10-00-00 -o regime_map.png
    torchfrac phase-diagram runA runB/run.nc sweep.nc
    torchfrac phase-diagram runA runB --t1 900 -o regime_map.png

Each argument is a run file, a run directory or a multirun directory (every job's run.nc, or its
run.partial.nc while the job runs or after it died: torchfrac.output.collect.open_run). The runs are
opened one by one (a sweep over H cannot be merged along member); a table of H, G0/Gamma0, ell0/xi, regime,
regime_v (c_s), regime_d (xi), wavelength_sat (xi), path_wander (xi) and a straight member's sub-threshold
mode (mode_wavelength, mode_amplitude, xi) is printed and the map drawn
(torchfrac.output.figures.figure_regime_map, as torchfrac figures does).

``--t1 T`` analyses every run only on its samples at t <= T tau (torchfrac.analysis.analyse_until: the regime
and the oscillation measures recomputed), so that runs of different lengths enter one map on the same time
span, as ``--t1`` does in torchfrac ensemble and torchfrac compare.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

from torchfrac.analysis import analyse_until
from torchfrac.output.collect import MergeError, StreamError, find_runs, open_run
from torchfrac.output.figures import DPI, MissingData, figure_regime_map, prepare, regime_table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="torchfrac phase-diagram", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("paths", nargs="+", help="run.nc files, run directories or multirun directories")
    ap.add_argument(
        "-o", "--output", type=Path, default=Path("regime_map.png"), help="PNG of the map (default: regime_map.png)"
    )
    ap.add_argument(
        "--t1", type=float, default=None, help="judge every run on t <= T1 tau (default: each run to its end)"
    )
    a = ap.parse_args(argv)
    try:
        files = find_runs(a.paths)
    except MergeError as e:
        print(f"phase_diagram: {e}", file=sys.stderr)
        return 2
    with ExitStack() as stack:
        try:
            opened = {str(f): stack.enter_context(open_run(f, load=False)) for f in files}
        except StreamError as e:
            print(f"phase_diagram: {e}", file=sys.stderr)
            return 2
        if a.t1 is not None:
            opened = {name: analyse_until(ds, a.t1) for name, ds in opened.items()}
        datasets = prepare(opened)
        try:
            print(regime_table(datasets))
            fig = figure_regime_map(datasets)
        except MissingData as e:
            print(f"phase_diagram: {e}", file=sys.stderr)
            return 1
    a.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.output, dpi=DPI)
    print(f"wrote {a.output}: {len(files)} run(s)" + ("" if a.t1 is None else f", judged on t <= {a.t1:g} tau"))
    return 0
