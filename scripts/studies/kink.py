"""Is a straight crack stable? Kick its path sideways from a checkpoint and measure how the kick grows or decays.

    python scripts/studies/kink.py ~/torchfrac-runs/figS2/base/job0 --offset 0.5 --run-for 400 --out kink05
    python scripts/studies/kink.py RUN_DIR --offset 0.5 --run-for 400 --no-sponge --out kink05_nosponge
    python scripts/studies/kink.py --reanalyse --out kink05 --window 13    # fit the run again, run nothing
    python scripts/studies/kink.py --plot kinks.png --studies kink05 kink05_nosponge   # draw studies, run nothing

Issue 43: a crack that runs straight at the paper's size may be stable, or unstable with a growth too slow to
show in the run. From the run's checkpoint (a steady crack), the fields around the tip are moved sideways by
``--offset`` xi (``kick.*`` at the resume, torchfrac.geometry.perturb.kink: the path bends to the offset over
``--behind`` xi behind the tip, the process zone ahead goes along), the run goes on for ``--run-for`` tau
(``--no-sponge``: with the treadmill's absorbing end layers off, geometry.sponge_strength=0, so waves reflected
at the window's ends reach the crack), and the wiggle of the tip's path about its local line after the kick is
fitted per unit crack length, and the offset of the line it settles on reported
(torchfrac.analysis.kink.excursion_growth). Writes OUT/run.nc (the whole series, the kicked part after the
checkpoint's time) and OUT/kink.json (the numbers; lengths xi, times tau, rates 1/xi), and prints them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from torchfrac.analysis.kink import WINDOW, excursion_growth, own_wiggle
from torchfrac.checkpoint import load_checkpoint
from torchfrac.diagnostics.tip import tip_position
from torchfrac.simulation import Simulation


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def growth(ds, b: int, t0: float, d_kick: float, y_line: float, window: float) -> dict:
    """excursion_growth of member ``b`` after the kick at ``t0`` tau, NaN as None (for JSON)."""
    mine = ds["time"].values > t0
    d, y = ds["d"].values[b], ds["tip_y"].values[b]
    before = own_wiggle(d[~mine], y[~mine], d_kick, window)
    g = excursion_growth(d[mine], y[mine], d_kick, y_line, window, before=before)
    return {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in g.items()}


def reanalyse(out: Path, window: float | None) -> int:
    """Fit OUT/run.nc again (another window, or a newer excursion_growth) and rewrite OUT/kink.json."""
    import xarray as xr

    info = json.loads((out / "kink.json").read_text())
    with xr.open_dataset(out / "run.nc") as ds:
        w = window or info["window_xi"]
        for r in info["members"]:
            r.update(growth(ds, r["member"], r["t_kick"], r["d_kick"], r["y_line"], w))
    info["window_xi"] = w
    (out / "kink.json").write_text(json.dumps(info, indent=1))
    report(info)
    return 0


def archive(out: Path, dest: Path) -> None:
    """kink.json and the series of OUT/run.nc (snapshots dropped) into ``dest``."""
    from torchfrac.output.collect import open_run, without_snapshots
    from torchfrac.output.netcdf import write_netcdf

    dest.mkdir(parents=True, exist_ok=True)
    (dest / "kink.json").write_text((out / "kink.json").read_text())
    write_netcdf(without_snapshots(open_run(out / "run.nc")), dest / "series.nc")
    print(f"archived {out} in {dest}")


def plot(png: Path, studies: list[Path], bin_xi: float = 20.0) -> int:
    """Draw each study's path after the kick (tip_y about the line it ran on before, against the crack length
    gained since the kick) and its rms wiggle about the local mean in ``bin_xi`` bins, one line per member."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    fig, (top, low) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for study in studies:
        info = json.loads((study / "kink.json").read_text())
        series = study / "series.nc" if (study / "series.nc").is_file() else study / "run.nc"
        with xr.open_dataset(series) as ds:
            for r in info["members"]:
                after = ds["time"].values > r["t_kick"]
                x = ds["d"].values[r["member"]][after] - r["d_kick"]
                y = ds["tip_y"].values[r["member"]][after] - r["y_line"]
                label = (f"{study.parent.name}/{study.name}: t = {r['t_kick']:.0f} tau, d = {r['d_kick']:.0f} xi, sponges "
                         f"{'on' if info['sponge'] else 'off'}")
                top.plot(x, y, lw=0.8, label=label)
                edges = np.arange(0.0, np.nanmax(x) + bin_xi, bin_xi)
                rms = [np.std(y[(x >= a) & (x < a + bin_xi)]) if ((x >= a) & (x < a + bin_xi)).any() else np.nan
                       for a in edges[:-1]]
                low.semilogy(edges[:-1] + bin_xi / 2, rms, "o-", ms=3, label=label)
    top.set_ylabel("tip_y - line (xi)")
    low.set_ylabel(f"rms wiggle per {bin_xi:g} xi (xi)")
    low.set_xlabel("crack length since the kick (xi)")
    top.legend(fontsize=7)
    fig.suptitle("kink studies: the path after a sideways kick")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    return 0


def report(info: dict) -> None:
    for r in info["members"]:
        print(f"member {r['member']} (G0/Gamma0 {r['G0_over_Gamma0']:g}): kick {info['offset_xi']:g} xi at d = "
              f"{r['d_kick']:.1f} xi (tip_y {r['tip_y_before']:.3f} -> {r['tip_y_after']:.3f} xi); settled "
              f"{r['offset']} xi off its line; wiggle {r['kick_window']} (kick window) then {r['initial']} -> "
              f"{r['final']} xi over {r['windows']} windows of {info['window_xi']:.1f} xi: rate "
              f"{r['rate']} +- {r['rate_err']} 1/xi -> {r['verdict']}; {r['regime']}, v_end {r['v_end']:.3f} c_s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", type=Path, nargs="?", help="a run directory (its checkpoint.pt) or a checkpoint "
                    "file (not with --reanalyse)")
    ap.add_argument("--offset", type=float, default=0.5, help="transverse offset of the kick (xi)")
    ap.add_argument("--behind", type=float, default=4.0, help="length behind the tip over which the path bends (xi)")
    ap.add_argument("--ahead", type=float, default=2.0, help="length ahead of the tip moved along (xi)")
    ap.add_argument("--run-for", type=float, default=400.0, help="simulated time after the kick (tau)")
    ap.add_argument("--no-sponge", action="store_true", help="treadmill's absorbing end layers off")
    ap.add_argument("--window", type=float, default=None,
                    help=f"envelope window of crack length (xi; default {WINDOW:g}, torchfrac.analysis.kink.WINDOW; "
                         "with --reanalyse: the study's own)")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--out", type=Path, default=None, help="output directory (required but with --plot)")
    ap.add_argument("--archive", type=Path, default=None,
                    help="also keep kink.json and the series (run.nc without snapshots) in this directory, e.g. "
                         "docs/reproduction/runs/figS2/kink/job0/sponge (scripts/studies/reproduce.py reports it)")
    ap.add_argument("--reanalyse", action="store_true",
                    help="run nothing: fit OUT/run.nc again with the kick recorded in OUT/kink.json")
    ap.add_argument("--plot", type=Path, default=None, metavar="PNG",
                    help="run nothing: draw the --studies (directories with kink.json and series.nc or run.nc)")
    ap.add_argument("--studies", type=Path, nargs="+", default=[], help="with --plot: the studies to draw")
    a = ap.parse_args(argv)
    if a.plot:
        if not a.studies:
            ap.error("--plot needs --studies")
        return plot(a.plot, a.studies)
    if a.out is None:
        ap.error("--out is required")
    if a.reanalyse:
        rc = reanalyse(a.out, a.window)
        if a.archive:
            archive(a.out, a.archive)
        return rc
    if a.checkpoint is None:
        ap.error("give the checkpoint (or a run directory) to kick")
    if a.threads:
        torch.set_num_threads(a.threads)
    ck = load_checkpoint(a.checkpoint)
    cfg = OmegaConf.create(ck["config_yaml"])
    t0 = float(ck["t"])
    cfg.resume = str(a.checkpoint)
    cfg.time.t_end = t0 + a.run_for
    a.out.mkdir(parents=True, exist_ok=True)
    cfg.output.path = str(a.out / "run.nc")
    cfg.output.progress = False
    cfg.output.snapshot_times = []
    cfg.output.snapshot_interval = None
    if a.no_sponge:
        cfg.geometry.sponge_strength = 0.0
    cfg.kick = {"offset": a.offset, "at": t0, "behind": a.behind, "ahead": a.ahead}
    sim = Simulation.from_config(cfg)  # kicked at the resume (torchfrac.config.KickConfig)
    if sim.geometry.moving_window is False:
        print("kink: the run is not a treadmill; the study is meant for a steady crack in a moving window",
              file=sys.stderr)
    rows = sim.recorder.series.rows
    tip_y = np.array(rows["tip_y"], dtype=np.float64)  # [time, member]
    d_series = np.array(rows["d"], dtype=np.float64)
    times = np.array(sim.recorder.series.time, dtype=np.float64)
    recent = times >= t0 - 50.0
    y_line = np.nanmean(tip_y[recent], axis=0)
    d_kick = d_series[-1]
    phi_before = ck["state"]["phi"].to(device=sim.device, dtype=sim.dtype)
    _, ty = tip_position(phi_before, sim.grid.dx, -0.5 * sim.grid.H)
    _, ty_after = tip_position(sim.state.phi, sim.grid.dx, -0.5 * sim.grid.H)
    wall = time.perf_counter()
    ds = sim.run()
    wall = time.perf_counter() - wall
    window = a.window or WINDOW
    results = []
    for b in range(ds.sizes["member"]):
        results.append({"member": b, "G0_over_Gamma0": float(ds["G0_over_Gamma0"].values[b]),
                        "ell0_over_xi": float(ds["ell0_over_xi"].values[b]), "t_kick": t0, "d_kick": float(d_kick[b]),
                        "y_line": float(y_line[b]), "tip_y_before": float(ty[b]), "tip_y_after": float(ty_after[b]),
                        "v_end": float(ds["v"].values[b][-1]), "regime": _text(ds["regime_name"].values[b]),
                        **growth(ds, b, t0, float(d_kick[b]), float(y_line[b]), window)})
    info = {"checkpoint": str(a.checkpoint), "offset_xi": a.offset, "behind_xi": a.behind, "ahead_xi": a.ahead,
            "run_for_tau": a.run_for, "sponge": not a.no_sponge, "window_xi": window, "wall_s": round(wall, 1),
            "units": "lengths xi, times tau, rate 1/xi (per unit crack length), speeds c_s", "members": results}
    (a.out / "kink.json").write_text(json.dumps(info, indent=1))
    report(info)
    print(f"wrote {a.out / 'kink.json'} ({wall:.0f} s)")
    if a.archive:
        archive(a.out, a.archive)
    return 0


if __name__ == "__main__":
    sys.exit(main())
