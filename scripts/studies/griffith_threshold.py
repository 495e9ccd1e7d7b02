"""The Griffith threshold of the discrete model in a strip: the lowest G0/Gamma0 at which the seed crack runs.

Each round is one batch: loads spread over the current bracket, every member
started as a run starts (``init.start`` of the config, by default the preload
below the threshold and the stretch ramp) and run until it reaches the end of
the strip, is arrested (its tip still for ``time.arrest_time`` tau) or
``time.t_end``. A member still moving at ``t_end`` without having reached
the end is ``creeping``: above the threshold, where the crack's speed falls
to zero with G0 - Gamma0 (the phi equation's kinetics), so close to it a
crack runs but slowly. The next round's bracket is the highest arrested and
the lowest running or creeping load; it stops when the bracket is narrower
than ``--tol``.

    python scripts/studies/griffith_threshold.py [--lo 0.9 --hi 1.2 --n 7 --rounds 2 --tol 0.01] \
        [--override geometry.H=12.6 ...] [--out outputs/griffith/threshold.json]

Prints each round's table (load, status, distance run in xi) and the final
bracket; writes them as JSON. The default strip is the griffith preset's
(H = 12.6 xi, W = 25.2 xi, seed tip at W/2).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import torchfrac
from torchfrac.simulation import STATUS_NAMES, Simulation

RAN = ("reached_end",)
STOPPED = ("arrested",)


def one_round(loads: list[float], overrides: list[str], t_end: float) -> list[dict]:
    """Run the loads as one batch; per load its status and how far its tip went (xi)."""
    cfg = torchfrac.compose(["experiment=griffith", f"load.G0_over_Gamma0=[{','.join(f'{g:.6g}' for g in loads)}]",
                             f"time.t_end={t_end}", "output.progress=true", "output.plot=false", *overrides])
    sim = Simulation.from_config(cfg)
    t0 = time.perf_counter()
    ds = sim.run()
    wall = time.perf_counter() - t0
    rows = []
    for b, g in enumerate(loads):
        status = STATUS_NAMES[int(ds.final_status.values[b])]
        x = ds.tip_x.values[b]
        d_run = float(np.nanmax(x) - x[0])
        rows.append({"G0_over_Gamma0": g, "status": status if status in RAN + STOPPED else "creeping",
                     "distance_xi": d_run, "t_end_tau": float(ds.time.values[-1]), "wall_s": wall})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lo", type=float, default=0.9, help="lowest load of the first round (G0/Gamma0)")
    ap.add_argument("--hi", type=float, default=1.2, help="highest load of the first round (G0/Gamma0)")
    ap.add_argument("--n", type=int, default=7, help="loads per round (one batch)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--tol", type=float, default=0.01, help="stop when the bracket is narrower (G0/Gamma0)")
    ap.add_argument("--t-end", type=float, default=150.0, help="time.t_end of each round (tau)")
    ap.add_argument("--override", action="append", default=[], help="a config override (repeatable)")
    ap.add_argument("--out", default="outputs/griffith/threshold.json")
    args = ap.parse_args()
    lo, hi = args.lo, args.hi
    history = []
    for r in range(args.rounds):
        loads = list(np.linspace(lo, hi, args.n))
        rows = one_round(loads, args.override, args.t_end)
        history.append(rows)
        print(f"round {r + 1}: loads {lo:.4f} .. {hi:.4f}, wall {rows[0]['wall_s']:.0f} s")
        for row in rows:
            print(f"  G0/Gamma0 = {row['G0_over_Gamma0']:.4f}  {row['status']:<11}  ran {row['distance_xi']:6.2f} xi")
        stopped = [row["G0_over_Gamma0"] for row in rows if row["status"] == "arrested"]
        ran = [row["G0_over_Gamma0"] for row in rows if row["status"] in ("reached_end", "creeping")]
        if not stopped or not ran:
            print("  the bracket cannot be narrowed from this round (no member on one side)")
            break
        lo, hi = max(stopped), min(ran)
        if hi < lo:
            print(f"  non-monotone: arrested up to {lo:.4f}, ran from {hi:.4f}")
            break
        print(f"  threshold in [{lo:.4f}, {hi:.4f}]")
        if hi - lo < args.tol:
            break
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"bracket": [lo, hi], "overrides": args.override, "rounds": history}, indent=1))
    print(f"Griffith threshold of the discrete model: G0/Gamma0 in [{lo:.4f}, {hi:.4f}] ({out})")


if __name__ == "__main__":
    main()
