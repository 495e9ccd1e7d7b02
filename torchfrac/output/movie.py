"""A movie of a run: the strain-energy snapshots of one member in the deformed frame, frame by frame.

Each frame draws e_strain/mu at the deformed node positions (x + u_x, y + u_y; broken material,
phi < 1/2, left white) on fixed axes and one colour scale, with the time, the tip speed and the
member's status (running, arrested, reached_end, diverged) in the frame. ``.mp4`` goes through the
ffmpeg binary of imageio-ffmpeg (``pip install 'torchfrac[movie]'``); ``.gif`` through Pillow.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib as mpl
import numpy as np
import xarray as xr
from matplotlib import animation
from matplotlib.cm import ScalarMappable
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure

from torchfrac.output.netcdf import STATUS_MEANINGS
from torchfrac.output.plot import deformed_frame, deformed_pcolormesh

MAX_POINTS_PER_SIDE = 400
FORMATS = ("mp4", "gif")


def ffmpeg_exe() -> str | None:
    """The ffmpeg binary shipped by imageio-ffmpeg, or None where it is not installed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg.get_ffmpeg_exe()


def default_format() -> str:
    """``mp4`` where imageio-ffmpeg is installed, else ``gif``."""
    return "mp4" if ffmpeg_exe() else "gif"


def movie_frames(ds: xr.Dataset, member: int) -> tuple[xr.Dataset, list[dict[str, object]]]:
    """The member's snapshots (strided to at most MAX_POINTS_PER_SIDE per side) and each frame's text data."""
    if ds.sizes.get("snapshot_time", 0) == 0 or "strain_energy" not in ds:
        raise ValueError("the run has no snapshots: record some with output.snapshot_interval (tau)")
    if not 0 <= member < ds.sizes["member"]:
        raise ValueError(f"member={member} is not in the run (members 0..{ds.sizes['member'] - 1})")
    stride = max(1, math.ceil(max(ds.sizes["x"], ds.sizes["y"]) / MAX_POINTS_PER_SIDE))
    snaps = ds[["strain_energy", "phi", "ux", "uy"]].isel(member=member, x=slice(None, None, stride),
                                                          y=slice(None, None, stride)).load()
    series = ds[["v", "status"]].isel(member=member)
    info = []
    for t in snaps["snapshot_time"].values:
        at = series.sel(time=t, method="nearest")
        info.append({"t": float(t), "v": float(at["v"]), "status": STATUS_MEANINGS[int(at["status"])]})
    return snaps, info


def _writer(fmt: str, fps: float) -> animation.AbstractMovieWriter:
    if fmt == "gif":
        return animation.PillowWriter(fps=fps)
    exe = ffmpeg_exe()
    if exe is None:
        raise RuntimeError("an .mp4 movie needs imageio-ffmpeg (pip install 'torchfrac[movie]'); "
                           "or write a .gif")
    mpl.rcParams["animation.ffmpeg_path"] = exe
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def write_movie(ds: xr.Dataset, path: str | os.PathLike[str], member: int = 0, fps: float = 8.0,
                dpi: int = 100) -> Path:
    """Write the movie of ``member`` to ``path`` (``.mp4`` or ``.gif``, ``fps`` frames per second); return
    the path."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"{path}: the movie must be .mp4 or .gif")
    snaps, info = movie_frames(ds, member)
    frames = [deformed_frame(snaps.isel(snapshot_time=i)) for i in range(len(info))]
    X = np.concatenate([f[0].ravel() for f in frames])
    Y = np.concatenate([f[1].ravel() for f in frames])
    vmax = max((float(f[2].max()) for f in frames if f[2].count()), default=1.0) or 1.0

    width = 10.0
    height = max(3.0, min(8.0, 0.85 * width * (np.ptp(Y) + 1e-9) / (np.ptp(X) + 1e-9) + 1.2))
    fig = Figure(figsize=(width, round(height * dpi / 2) * 2 / dpi), dpi=dpi, layout="constrained")
    ax = fig.subplots()
    norm = PowerNorm(gamma=0.5, vmin=0.0, vmax=vmax)
    cmap = mpl.colormaps["viridis"].with_extremes(bad="white")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="e_strain/μ")
    ax.set_xlim(float(X.min()), float(X.max()))
    ax.set_ylim(float(Y.min()), float(Y.max()))
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("X = x + u_x [ξ]")
    ax.set_ylabel("Y = y + u_y [ξ]")
    g0 = float(ds["G0_over_Gamma0"][member])
    ax.set_title(f"strain energy in the deformed frame, member {member} (G0/Γ0 = {g0:.3g})")
    label = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", ha="left", family="monospace",
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"}, zorder=3)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = _writer(fmt, fps)
    mesh = None
    with writer.saving(fig, str(path), dpi):
        for (X_f, Y_f, energy), text in zip(frames, info, strict=True):
            if mesh is not None:
                mesh.remove()
            mesh = deformed_pcolormesh(ax, X_f, Y_f, energy, cmap=cmap, norm=norm, rasterized=True)
            label.set_text(f"t = {text['t']:8.2f} τ   v = {text['v']:5.3f} c_s   {text['status']}")
            writer.grab_frame()
    return path
