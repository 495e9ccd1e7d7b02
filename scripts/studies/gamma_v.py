"""Gamma(v) measured two ways (issue 12; the paper's Fig. S4 inset), one plot.

1. Accelerating centred cracks (``geometry=centered``) at G0/Gamma0 = 2, 3, 4, 6 in one batch: the J-integral's
   G against the tip speed while each crack accelerates (``torchfrac.analysis.fracture_energy``).
2. Steady treadmill cracks (``geometry=treadmill``) at G0/Gamma0 between 1 and 1.3 in one batch: a crack at a
   steady speed v_ss with steady fields takes Gamma(v_ss) per unit advance, its band's surface energy plus its
   dissipation (``steady_fracture_energy``); G0 is its upper bound (part of it leaves through the window's ends).

Both at the same material (ell0/xi, beta); the runs go to ``--out`` (run_centered.nc, run_treadmill.nc), the
plot to ``--plot``; a run already there is reused (``--rerun`` to redo it). Prints both curves and
Gamma(0.92 c_s)/Gamma_0. The defaults are a small CPU study (a few minutes per batch on 2 cores); the paper's
strips are H = 300 xi.

    python scripts/studies/gamma_v.py [--H 20.37] [--ell0 1.45] [--dt 0.005] [--dx 0.21] [--out outputs/gamma_v]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import xarray as xr

import torchfrac
from torchfrac.analysis import fracture_energy, steady_fracture_energy


def run(path: Path, overrides: list[str], rerun: bool) -> xr.Dataset:
    if path.exists() and not rerun:
        print(f"reusing {path}")
        return xr.open_dataset(path)
    t0 = time.perf_counter()
    torchfrac.simulate(torchfrac.compose([*overrides, "output.plot=false", "output.checkpoint_interval=null"]), path)
    print(f"{path}: {time.perf_counter() - t0:.0f} s wall")
    return xr.open_dataset(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--H", type=float, default=20.37, help="strip height (xi)")
    ap.add_argument("--ell0", type=float, default=1.45, help="ell0/xi of both batches")
    ap.add_argument("--dx", type=float, default=0.21)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--centered-loads", default="2,3,4,6")
    ap.add_argument("--centered-W", type=float, default=99.96, help="centred strip length (xi)")
    ap.add_argument("--treadmill-loads", default="1.05,1.1,1.2,1.3")
    ap.add_argument("--treadmill-W", type=float, default=40.11)
    ap.add_argument("--treadmill-t", type=float, default=400.0, help="treadmill run time (tau)")
    ap.add_argument("--extra", nargs="*", default=[], help="more overrides for both batches")
    ap.add_argument("--out", default="outputs/gamma_v")
    ap.add_argument("--plot", default="docs/gamma_v.png")
    ap.add_argument("--rerun", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    common = [f"geometry.H={a.H}", f"material.ell0_over_xi={a.ell0}", f"grid.dx={a.dx}", f"time.dt={a.dt}",
              "output.interval=0.5", *a.extra]
    cen = run(out / "run_centered.nc",
              [*common, "geometry=centered", f"geometry.W={a.centered_W}", "geometry.seed_length=10",
               f"load.G0_over_Gamma0=[{a.centered_loads}]", "time.t_end=300"], a.rerun)
    tre = run(out / "run_treadmill.nc",
              [*common, "geometry=treadmill", f"geometry.W={a.treadmill_W}",
               f"load.G0_over_Gamma0=[{a.treadmill_loads}]", f"time.t_end={a.treadmill_t}"], a.rerun)
    acc = fracture_energy(cen, v_at=0.92)
    ss = steady_fracture_energy(tre, tail=0.3, tolerance=0.03)  # v sampled every 0.5 tau scatters by ~2 %
    print(f"\naccelerating centred cracks (G0/Gamma0 = {a.centered_loads}), J-integral G in bins of v:")
    print(f"{'v [c_s]':>8} {'Gamma/Gamma0':>13} {'spread':>8} {'members':>8}")
    for v, g, s, n in zip(acc.v.values, acc.Gamma.values, acc.Gamma_std.values, acc.n_members.values):
        if n:
            print(f"{v:8.2f} {g:13.3f} {s:8.3f} {n:8d}")
    print(f"Gamma(0.92 c_s)/Gamma0 = {float(acc.Gamma_vc_over_Gamma0):.3f} (paper: 1.2)")
    print("\nsteady treadmill cracks: Gamma(v_ss), what the crack takes per unit advance (band + dissipation)")
    print(f"{'G0/Gamma0':>10} {'v_ss [c_s]':>11} {'std':>7} {'T+U grows':>9} {'steady':>7} {'takes':>7} "
          f"{'mean J G':>9}")
    for g0, v, s, f, st, tk, gm in zip(ss.G0_over_Gamma0.values, ss.v_ss.values, ss.v_ss_std.values,
                                       ss.field_growth.values, ss.steady.values, ss.taken.values, ss.G_mean.values):
        print(f"{g0:10.2f} {v:11.3f} {s:7.3f} {f:9.3f} {bool(st)!s:>7} {tk:7.3f} {gm:9.3f}")
    acc.to_netcdf(out / "fracture_energy.nc")
    ss.to_netcdf(out / "steady_fracture_energy.nc")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for m in range(cen.sizes["member"]):
        sel = acc.pair_member.values == m
        ax.plot(acc.pair_v.values[sel], acc.pair_G.values[sel], ".", ms=2, alpha=0.4,
                label=f"centred, G0/Gamma0 = {float(cen.G0_over_Gamma0[m]):g}")
    ok = acc.n_members.values > 0
    ax.errorbar(acc.v.values[ok], acc.Gamma.values[ok], yerr=acc.Gamma_std.values[ok], color="k", lw=1.2,
                capsize=2, label="centred: binned mean +- spread")
    st = ss.steady.values
    ax.errorbar(ss.v_ss.values[st], ss.taken.values[st], xerr=ss.v_ss_std.values[st], fmt="s", color="C3", ms=6,
                mfc="none", label="treadmill, steady: Gamma(v_ss) = band + dissipation")
    ax.plot(ss.v_ss.values, ss.G0_over_Gamma0.values, "v", color="C3", ms=4, alpha=0.5, label="treadmill: G0 (bound)")
    ax.axvline(0.92, color="0.6", ls=":", lw=1)
    ax.set_xlabel("crack speed v [c_s]")
    ax.set_ylabel("Gamma(v) / Gamma_0")
    ax.set_title(f"Gamma(v), ell0/xi = {a.ell0:g}, H = {a.H:g} xi, dx = {a.dx:g} xi, dt = {a.dt:g} tau", fontsize=9)
    ax.set_xlim(0, 1.05)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    Path(a.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.plot, dpi=130)
    print(f"wrote {a.plot}")


if __name__ == "__main__":
    main()
