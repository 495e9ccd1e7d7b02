"""Overview figure of a torchfrac run (crack path, tip speed, deformed strain-energy map)."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import matplotlib as mpl
import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure

RAYLEIGH_SPEED = 0.9325
"""Rayleigh wave speed c_R in units of c_s (incompressible solid in plane stress)."""

MAX_POINTS_PER_SIDE = 600


def _member_label(ds: xr.Dataset, member: int) -> str:
    g0 = float(ds["G0_over_Gamma0"][member])
    ell0 = float(ds["ell0_over_xi"][member])
    return f"{member}: G0/Γ0={g0:.3g}, ℓ0/ξ={ell0:.3g}"


def _plot_path(ax: Axes, ds: xr.Dataset) -> None:
    for m in range(ds.sizes["member"]):
        ax.plot(ds["tip_x"][m], ds["tip_y"][m], label=_member_label(ds, m))
    ax.set_title("(a) crack tip path (material frame)")
    ax.set_xlabel("tip x [ξ]")
    ax.set_ylabel("tip y [ξ]")
    ax.legend(fontsize="small")


def _plot_speed(ax: Axes, ds: xr.Dataset) -> None:
    for m in range(ds.sizes["member"]):
        ax.plot(ds["d"][m], ds["v"][m], label=_member_label(ds, m))
    ax.axhline(RAYLEIGH_SPEED, color="k", linestyle="--", linewidth=1, label="c_R")
    ax.set_title("(b) crack tip speed")
    ax.set_xlabel("propagation distance d [ξ]")
    ax.set_ylabel("v / c_s")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small")


def deformed_frame(snap: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ma.MaskedArray]:
    """One member's snapshot in the deformed frame: node positions X = x + u_x, Y = y + u_y (xi) and
    e_strain/mu, masked where broken (phi < 1/2) or not finite (non-finite u counts as 0 in X, Y)."""
    x, y = np.meshgrid(snap["x"].values, snap["y"].values)
    ux = snap["ux"].values.astype(np.float64)
    uy = snap["uy"].values.astype(np.float64)
    energy = snap["strain_energy"].values.astype(np.float64)
    bad = ~(np.isfinite(ux) & np.isfinite(uy))
    ux[bad] = 0.0
    uy[bad] = 0.0
    hidden = bad | ~np.isfinite(energy) | ~(snap["phi"].values >= 0.5)
    return x + ux, y + uy, np.ma.masked_where(hidden, energy)


def deformed_pcolormesh(ax: Axes, X: np.ndarray, Y: np.ndarray, energy: np.ma.MaskedArray, **kw):
    """``ax.pcolormesh`` of node values on the deformed frame of :func:`deformed_frame`, cells centred on the nodes.

    Matplotlib infers the cell edges at the midpoints between neighbouring nodes and warns where the deformed
    coordinates are not monotonic. They fold only where the material is broken (an open crack's band), which
    :func:`deformed_frame` hides (phi < 1/2), so that warning is silenced here and nowhere else.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The input coordinates to pcolormesh", category=UserWarning)
        return ax.pcolormesh(X, Y, energy, shading="auto", **kw)


def _plot_snapshot(fig: Figure, ax: Axes, ds: xr.Dataset) -> None:
    ax.set_title("(c) e_strain/μ, deformed frame, member 0")
    if "strain_energy" not in ds or ds.sizes.get("snapshot_time", 0) == 0:
        ax.text(
            0.5, 0.5, "no snapshot", ha="center", va="center", transform=ax.transAxes
        )
        ax.set_axis_off()
        return
    stride = max(1, math.ceil(max(ds.sizes["x"], ds.sizes["y"]) / MAX_POINTS_PER_SIDE))
    snap = ds.isel(
        snapshot_time=-1,
        member=0,
        x=slice(None, None, stride),
        y=slice(None, None, stride),
    )
    X, Y, energy = deformed_frame(snap)
    vmax = float(energy.max()) if energy.count() else 1.0
    norm = PowerNorm(gamma=0.5, vmin=0.0, vmax=vmax if vmax > 0 else 1.0)
    cmap = mpl.colormaps["viridis"].with_extremes(bad="white")
    mesh = deformed_pcolormesh(ax, X, Y, energy, cmap=cmap, norm=norm, rasterized=True)
    fig.colorbar(mesh, ax=ax, label="e_strain/μ")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"X = x + u_x [ξ]   (t = {float(snap['snapshot_time']):.4g} τ)")
    ax.set_ylabel("Y = y + u_y [ξ]")


def plot_run(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Save a 3-panel PNG overview of the run to path; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(18, 5.5), layout="constrained")
    ax_path, ax_speed, ax_snap = fig.subplots(1, 3)
    _plot_path(ax_path, ds)
    _plot_speed(ax_speed, ds)
    _plot_snapshot(fig, ax_snap, ds)
    fig.savefig(path, dpi=120)
    return path
