"""The broken band behind a crack tip, from checkpoints or a run's field snapshots: width and off-path reach by
distance behind the tip (torchfrac.analysis.wake), and a picture of phi around the path.

    python scripts/studies/wake.py ~/torchfrac-runs/figS2/base/job0.t4000 ~/torchfrac-runs/figS2/base/job0
    python scripts/studies/wake.py RUN/run.nc RUNS/JOB.snapshots/segment00.nc --member 0 --png wake.png
    python scripts/studies/wake.py RUNS/JOB/run.nc --times 2000 2200 2300 --png split.png

Each source is a checkpoint (a checkpoint.pt or the run directory holding one: its phi at its time) or a run.nc
with field snapshots (each snapshot). Prints, per source and time, band_width (the median broken length of a
node column, xi) and band_span (the largest half-span of broken nodes, xi: side branches) in bins of ``--bin`` xi
behind the tip, and with ``--png`` draws phi from ``--behind`` xi behind the tip to 20 xi ahead of it.
``--opening`` adds, per snapshot of a run.nc (its uy), the crack's largest opening across +-5 xi behind the tip,
where it is, and its ratio to eps_yy H, the relaxed halves' opening (torchfrac.analysis.wake.snapshot_openings).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr
from omegaconf import OmegaConf

from torchfrac.analysis.wake import band_profile, snapshot_fields, snapshot_opening_profiles, snapshot_openings
from torchfrac.checkpoint import load_checkpoint


def checkpoint_field(path: Path, member: int) -> tuple[float, float, xr.DataArray]:
    """(t in tau, tip_x in xi, phi on material-frame coordinates in xi) of a checkpoint's member."""
    ck = load_checkpoint(path)
    cfg = OmegaConf.create(ck["config_yaml"])
    dx = float(cfg.grid.dx)
    phi = ck["state"]["phi"][member, 0].double().numpy()
    ny, nx = phi.shape
    offset = float(ck["host"]["window_columns"][member]) * dx if "window_columns" in ck["host"] else 0.0
    x = np.arange(nx) * dx + offset
    y = (np.arange(ny) - (ny - 1) / 2) * dx
    tip = float(ck["host"]["last_tip_x"][member])
    return float(ck["t"]), tip, xr.DataArray(phi, dims=("y", "x"), coords={"y": y, "x": x})


def fields(source: Path, member: int) -> list[tuple[str, float, float, xr.DataArray]]:
    """(label, t, tip_x, phi) of each field in a source (checkpoint, run directory or run.nc with snapshots)."""
    if source.suffix == ".nc":
        with xr.open_dataset(source) as ds:
            try:
                return [(source.name, t, tip, phi) for t, tip, phi in snapshot_fields(ds, member)]
            except ValueError as e:
                raise SystemExit(f"wake: {source}: {e}") from None
    ck = source / "checkpoint.pt" if source.is_dir() else source
    t, tip, phi = checkpoint_field(ck, member)
    return [(str(ck.parent.name), t, tip, phi)]


def nearest(times: np.ndarray, wanted: list[float] | None) -> list[int]:
    """Indices of the fields nearest each of the ``wanted`` times (tau), in order, once each; all without."""
    if not wanted:
        return list(range(len(times)))
    return sorted({int(np.argmin(np.abs(times - t))) for t in wanted})


def openings(sources: list[Path], member: int, times: list[float] | None, png: Path | None = None) -> int:
    """Print each snapshot's largest opening behind the tip (snapshot_openings) of the run.nc sources; ``png``:
    draw their opening profiles (over eps_yy H, against the distance behind the tip over H), a panel a source."""
    panels = []
    for source in sources:
        if source.suffix != ".nc":
            raise SystemExit(f"wake: --opening reads a run.nc's uy snapshots, not {source}")
        with xr.open_dataset(source.expanduser()) as ds:
            try:
                profiles = snapshot_opening_profiles(ds, member)
            except ValueError as e:
                raise SystemExit(f"wake: {source}: {e}") from None
            out = snapshot_openings(ds, member, profiles=profiles)
            H = float(ds.attrs.get("H", ds["y"].values.max() - ds["y"].values.min()))  # a raw stream: its height
        print(f"{source.name}: opening across +-{out.attrs['gauge']:g} xi; eps_yy H = "
              f"{out.attrs['static_opening']:.3g} xi: t (tau) / peak opening (xi) / behind the tip (xi) / overshoot")
        ts = out["snapshot_time"].values
        keep = nearest(ts, times)
        for k in keep:
            print(f"  {ts[k]:6.0f} {out['peak_opening'].values[k]:7.2f} {out['peak_behind'].values[k]:7.1f} "
                  f"{out['overshoot'].values[k]:6.3f}")
        if png:
            panels.append((source, H, out.attrs["static_opening"], [profiles[k] for k in keep]))
    if png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.6 * len(panels) + 0.4), squeeze=False)
        for ax, (source, H, static, profiles) in zip(axes[:, 0], panels):
            for t, op in profiles:
                ax.plot(op["behind"].values / H, op.values / static, lw=0.9, label=f"t = {t:.0f} tau")
            ax.axhline(1.0, color="k", lw=0.5)
            ax.set_title(f"{'/'.join(source.parts[-4:])}: H = {H:g} xi, eps_yy H = {static:.3g} xi", fontsize=8)
            ax.set_ylabel("opening / (eps_yy H)")
            ax.legend(fontsize=6, ncol=2)
        axes[-1, 0].set_xlabel("distance behind the tip / H")
        fig.tight_layout()
        fig.savefig(png, dpi=110)
        print(f"wrote {png}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", type=Path)
    ap.add_argument("--member", type=int, default=0)
    ap.add_argument("--bin", type=float, default=10.0, help="bin width behind the tip (xi)")
    ap.add_argument("--behind", type=float, default=150.0, help="how far behind the tip to read and draw (xi)")
    ap.add_argument("--png", type=Path, help="draw phi around the path of each field")
    ap.add_argument("--times", type=float, nargs="+", help="only the field nearest each of these times (tau)")
    ap.add_argument("--opening", action="store_true",
                    help="the crack's opening behind the tip per snapshot (run.nc sources with uy)")
    a = ap.parse_args(argv)
    if a.opening:
        return openings(a.sources, a.member, a.times, a.png)
    found = [f for s in a.sources for f in fields(s.expanduser(), a.member)]
    if a.times:
        if not found:
            raise SystemExit("wake: no field in the sources")
        found = [found[i] for i in nearest(np.array([f[1] for f in found]), a.times)]
    for label, t, tip, phi in found:
        prof = band_profile(phi, tip, a.bin, a.behind)
        print(f"{label} t = {t:.0f} tau, tip at x = {tip:.1f} xi: behind (xi) / band_width (xi) / band_span (xi)")
        for b, w, s in zip(prof["behind"].values, prof["band_width"].values, prof["band_span"].values):
            print(f"  {b:6.0f} {w:6.2f} {s:6.2f}")
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(found), 1, figsize=(12, 1.9 * len(found) + 0.5), squeeze=False)
        for ax, (label, t, tip, phi) in zip(axes[:, 0], found):
            near = phi.sel(x=slice(tip - a.behind, tip + 20.0))
            head = near.sel(x=slice(tip - 2.0, tip + 0.5))
            rows = head["y"].values[(head.values < 0.5).any(axis=1)]
            yc = float(np.median(rows)) if rows.size else 0.0  # centred on the tip (a branch may run far off y = 0)
            near = near.sel(y=slice(yc - 16.0, yc + 16.0))
            ax.imshow(near.values, origin="lower", cmap="gray", vmin=0, vmax=1, aspect="equal",
                      extent=(float(near.x[0]) - tip, float(near.x[-1]) - tip, float(near.y[0]), float(near.y[-1])))
            ax.set_title(f"{label}: phi at t = {t:.0f} tau", fontsize=9)
            ax.set_ylabel("y (xi)")
        axes[-1, 0].set_xlabel("x - tip_x (xi)")
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)
        print(f"wrote {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
