"""Where a run's energy went, per unit crack advance: torchfrac budget RUN [--tail 0.3] [--span T] [--between T0 T1].

RUN is a run.nc, a run directory or a run.partial.nc (a run in progress reads from its stream). Per member it
prints, in Gamma_0 per unit crack advance (torchfrac.analysis.crack_budget): what the crack takes (the band's
surface energy per unit length plus the dissipation), the growth of the window's kinetic plus elastic energy,
the treadmill's net inflow, what leaves through the window's ends besides the band, and the energy identity's
residual; then whether the crack is steady (speed and fields, torchfrac.analysis.steady_fracture_energy) and
the J-integral's mean G beside it. Over the last ``--tail`` of the samples, over ``--between T0 T1`` (tau), or
in consecutive spans of ``--span`` tau (how the budget changes as the run goes).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from torchfrac.analysis import crack_budget, steady_fracture_energy
from torchfrac.tools._common import open_one

COLUMNS = ("taken", "band", "dissipation", "field_growth", "inflow", "ends", "residual")
"""crack_budget's variables, in the order printed."""


def _row(label: str, budget, m: int) -> str:
    return f"{label:>16} " + " ".join(f"{float(budget[k].values[m]):>12.3f}" for k in COLUMNS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="torchfrac budget", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="run.nc, a run directory or a run.partial.nc")
    ap.add_argument("--tail", type=float, default=0.3, help="fraction of the samples at the end (default 0.3)")
    ap.add_argument("--between", type=float, nargs=2, metavar=("T0", "T1"), help="a span of time (tau)")
    ap.add_argument("--span", type=float, default=None, help="consecutive spans of this many tau")
    a = ap.parse_args(argv)
    if not 0.0 < a.tail <= 1.0:
        ap.error(f"--tail {a.tail}: give a fraction in (0, 1]")
    if a.span is not None and not a.span > 0.0:
        ap.error(f"--span {a.span}: give a positive number of tau")
    opened = open_one(a.run, "budget")
    if opened is None:
        return 2
    path, ds = opened
    t = ds["time"].values
    if a.span is not None:
        starts = np.arange(float(t[0]), float(t[-1]), a.span)
        spans = [(s, min(s + a.span, float(t[-1]))) for s in starts]
    elif a.between is not None:
        spans = [tuple(a.between)]
    else:
        spans = [None]
    budgets = [crack_budget(ds, a.tail) if s is None else crack_budget(ds, between=s) for s in spans]
    ss = steady_fracture_energy(ds, a.tail) if "v" in ds and "G0_over_Gamma0" in ds else None
    print(f"{path}: {ds.attrs.get('geometry', '?')}, H = {ds.attrs.get('H', '?')} xi, W = {ds.attrs.get('W', '?')} "
          f"xi, to t = {float(t[-1]):g} tau; per unit crack advance, in Gamma_0")
    for m in range(ds.sizes["member"]):
        G0 = float(ds["G0_over_Gamma0"].values[m]) if "G0_over_Gamma0" in ds else math.nan
        print(f"\nmember {m}: G0/Gamma0 = {G0:g}")
        print(f"{'span [tau]':>16} " + " ".join(f"{k:>12}" for k in COLUMNS))
        for s, b in zip(spans, budgets, strict=True):
            print(_row(f"last {a.tail:.0%}" if s is None else f"{s[0]:g}-{s[1]:g}", b, m))
        if ss is not None:
            F = float(ss["field_growth"].values[m])
            fields = ("not known" if not math.isfinite(F) else
                      "steady" if bool(ss["fields_steady"].values[m]) else "growing")
            speed = "steady" if bool(ss["speed_steady"].values[m]) else "not steady"
            gamma = (f"Gamma(v_ss) = {float(ss['Gamma'].values[m]):.3f}" if bool(ss["steady"].values[m])
                     else "no steady state")
            print(f"over the last {a.tail:.0%}: v {float(ss['v_ss'].values[m]):.4f} c_s, speed {speed}, fields "
                  f"{fields}: {gamma}; J-integral G {float(ss['G_mean'].values[m]):.3f}")
    return 0
