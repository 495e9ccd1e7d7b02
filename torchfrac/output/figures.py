"""The paper's figures and the regime map, drawn from run datasets (matplotlib, Agg; no torch).

Chen, Bouchbinder & Karma, Nature Physics 13, 1186 (2017). One function per panel: each takes the datasets
(a sequence of run Datasets, or a mapping name -> Dataset; several files may be the runs of a sweep) and an
Axes, or returns a Figure, and raises :class:`MissingData` naming what the data lack. :func:`draw_figures`
writes every panel the data allow as ``<name>.png`` and logs why it skipped the others. Datasets without the
oscillation and regime variables get them from :func:`torchfrac.analysis.analyse_run`.

Units: lengths xi, speeds c_s, G and Gamma in Gamma_0, ell0 = Gamma_0 / mu in xi (``ell0_over_xi``), so that
Gamma / mu = (Gamma / Gamma_0) ell0 in xi. What each panel needs:

- ``fig2c`` (:func:`panel_2c`): ``v``, ``vx``, ``vy``, ``d`` and the global attribute ``H`` of a strip or
  treadmill run; each member of a batch of at most 4, else its first oscillating member; onset at onset_d / H.
- ``fig2d`` (:func:`panel_2d`): an oscillating member (``amplitude``, ``wavelength``), ``ell0_over_xi``, ``H``.
- ``fig3`` (:func:`panel_3`): members at >= 2 loads ``G0_over_Gamma0`` on one H; v_c marked at the onset.
- ``fig4a`` (:func:`panel_4a`): >= 2 oscillating members with different ``ell0_over_xi`` and the series ``G``:
  ``wavelength_sat`` against Gamma(v_c) / mu = G(onset) ell0, with a least-squares line.
- ``figS4`` (:func:`panel_s4`): a centred crack (``crack_length``) and H: v against a / H, and an inset
  Gamma(v) (:func:`torchfrac.analysis.fracture_energy`) where the run has ``G``.
- ``figS2`` (:func:`panel_s2`): strip or treadmill runs at >= 2 widths H (``tip_x``, ``tip_y``).
- ``fig2a`` (:func:`figure_2a`): snapshots (``strain_energy``, ``phi``, ``ux``, ``uy``) and the tip track.
- ``regime_map`` (:func:`figure_regime_map`): ``regime`` of strip or treadmill members against
  ``G0_over_Gamma0`` and ``ell0_over_xi``, one panel per H (and geometry), hollow where a straight path
  ``wandered``; centred cracks are left out.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib as mpl
import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullLocator

from torchfrac.analysis import REGIMES, analyse_run, fracture_energy
from torchfrac.analysis._flags import free_samples, smoothed_at
from torchfrac.output.plot import MAX_POINTS_PER_SIDE, RAYLEIGH_SPEED, deformed_frame, deformed_pcolormesh

log = logging.getLogger(__name__)

Datasets = Sequence[xr.Dataset] | Mapping[str, xr.Dataset]

ANALYSIS_VARS = ("amplitude", "wavelength", "onset_d", "onset_time", "v_c", "wavelength_sat",
                 "wavelength_sat_std", "regime", "path_wander", "wandered", "mode_wavelength", "mode_amplitude")
"""Variables of :func:`torchfrac.analysis.analyse_run` the panels read."""

MAX_BATCH = 4
"""Members drawn one by one in Figs. 2c and 2d (a larger batch shows one member)."""

ONSET_SAMPLES = 5
"""Samples of G averaged around the oscillation onset for Gamma(v_c) (Fig. 4a)."""

SNAPSHOTS_2A = 4
"""Snapshots in the row of Fig. 2a (evenly spaced among the recorded ones)."""

ZOOM_LENGTH = 80.0
"""Side of the zoom around the tip in Fig. 2a (xi; at most H): 0.7 of it behind the tip, 0.6 across."""

DPI = 110

COLOURS = mpl.colormaps["tab10"].colors

REGIME_STYLE: dict[str, tuple[str, str]] = {
    "arrested": ("0.45", "s"), "straight": ("tab:blue", "o"), "oscillating": ("tab:green", "^"),
    "tip_split": ("tab:orange", "D"), "diverged": ("tab:red", "X"),
}
"""Colour and marker of each regime on the map."""

SPEED_STYLES = (("v", "-", "v"), ("vx", "-.", "v_x"), ("vy", ":", "v_y"))


class MissingData(ValueError):
    """A panel the datasets cannot give; the message says what is missing."""


@dataclass(frozen=True, eq=False)
class Member:
    """Member ``index`` (along ``member``) of the dataset ``ds``, named ``source``."""

    ds: xr.Dataset
    index: int
    source: str

    def series(self, name: str) -> np.ndarray:
        """The member's (member, time) variable ``name`` as float64 over time; NaN where the dataset has none."""
        if name not in self.ds:
            return np.full(self.ds.sizes["time"], np.nan)
        return np.asarray(self.ds[name].isel(member=self.index).values, dtype=np.float64)

    def value(self, name: str) -> float:
        """The member's per-member variable or coordinate ``name`` as a float; NaN where the dataset has none."""
        if name not in self.ds.variables or self.ds[name].dims != ("member",):
            return float("nan")
        return float(self.ds[name].values[self.index])

    @property
    def time(self) -> np.ndarray:
        """Sample times (tau)."""
        return np.asarray(self.ds["time"].values, dtype=np.float64)

    @property
    def H(self) -> float:
        """Strip width H (xi) from the global attributes; NaN where not recorded."""
        h = self.ds.attrs.get("H")
        return float(h) if h is not None else float("nan")

    @property
    def G0(self) -> float:
        """Load G0 / Gamma0."""
        return self.value("G0_over_Gamma0")

    @property
    def ell0(self) -> float:
        """ell0 / xi."""
        return self.value("ell0_over_xi")

    @property
    def geometry(self) -> str:
        """The run's geometry (strip, treadmill, centered)."""
        return str(self.ds.attrs.get("geometry", "strip"))

    @property
    def centred(self) -> bool:
        """A centred crack: geometry centered, or a finite crack_length."""
        return self.geometry == "centered" or bool(np.isfinite(self.series("crack_length")).any())

    @property
    def regime(self) -> str:
        """The regime word (``regime`` and its flag_meanings); '-' where the dataset has none."""
        if "regime" not in self.ds:
            return "-"
        words = str(self.ds["regime"].attrs.get("flag_meanings", " ".join(REGIMES))).split()
        code = int(self.ds["regime"].values[self.index])
        return words[code] if 0 <= code < len(words) else f"code {code}"

    @property
    def label(self) -> str:
        """Legend label: member index, load and ell0."""
        return f"{self.index}: G0/Γ0={self.G0:.3g}, ℓ0/ξ={self.ell0:.3g}"


def dataset_name(ds: xr.Dataset, i: int) -> str:
    """A dataset's name: the file it was opened from, else ``dataset i``."""
    source = ds.encoding.get("source")
    return str(source) if source else f"dataset {i}"


def short_name(name: str) -> str:
    """A file name for titles: ``job/run.nc`` for a run directory's file, else the file's name."""
    p = Path(name)
    if p.name == "run.nc" and p.parent.name:
        return f"{p.parent.name}/{p.name}"
    return p.name or name


def analysed(ds: xr.Dataset) -> xr.Dataset:
    """ds with analyse_run's oscillation and regime variables (computed only where one is missing) and every
    variable but the snapshot fields in memory (a lazily opened file is read once)."""
    for var in ds.variables.values():
        if not {"x", "y"} & set(var.dims):
            var.load()
    if all(name in ds for name in ANALYSIS_VARS):
        return ds
    return analyse_run(ds)


def prepare(datasets: Datasets) -> dict[str, xr.Dataset]:
    """The datasets by name, each with the analysis variables (:func:`analysed`)."""
    items = datasets.items() if isinstance(datasets, Mapping) else (
        (dataset_name(ds, i), ds) for i, ds in enumerate(datasets))
    return {name: analysed(ds) for name, ds in items}


def members(datasets: Datasets) -> list[Member]:
    """Every member of every dataset, in order."""
    return [Member(ds, i, name) for name, ds in prepare(datasets).items() for i in range(ds.sizes["member"])]


def sources_line(ms: Sequence[Member]) -> str:
    """``data: a.nc, b.nc`` naming the datasets of ``ms`` (the first three and a count beyond)."""
    names = list(dict.fromkeys(short_name(m.source) for m in ms))
    shown = names if len(names) <= 4 else [*names[:3], f"+ {len(names) - 3} more"]
    return "data: " + ", ".join(shown)


def _title(text: str, ms: Sequence[Member]) -> str:
    return f"{text}\n{sources_line(ms)}"


def _finite(x: float) -> bool:
    return bool(np.isfinite(x))


def _H_key(h: float) -> float:
    return float(f"{h:.6g}") if _finite(h) else math.inf


def _run_members(datasets: Datasets, names: Sequence[str], what: str, need_H: bool = True) -> list[Member]:
    """Strip or treadmill members whose dataset has the variables ``names`` (and the attribute H); MissingData
    naming the first requirement none meets."""
    ms = [m for m in members(datasets) if not m.centred]
    if not ms:
        raise MissingData(f"{what} needs a strip or treadmill run (the datasets hold none)")
    for name in names:
        ms = [m for m in ms if name in m.ds]
        if not ms:
            raise MissingData(f"{what} needs the variable {name} (no strip or treadmill run has it)")
    if need_H:
        ms = [m for m in ms if _finite(m.H)]
        if not ms:
            raise MissingData(f"{what} needs the global attribute H (xi) of a strip or treadmill run")
    return ms


def _one_dataset(ms: Sequence[Member]) -> list[Member]:
    """The members of ms from the first dataset among them."""
    return [m for m in ms if m.ds is ms[0].ds]


def _small_batch(ms: Sequence[Member]) -> list[Member]:
    """ms when at most MAX_BATCH, else its first oscillating member (or its first)."""
    if len(ms) <= MAX_BATCH:
        return list(ms)
    return [next((m for m in ms if m.regime == "oscillating"), ms[0])]


def _by_H(ms: Sequence[Member]) -> dict[float, list[Member]]:
    """ms grouped by strip width H (xi, to 6 digits; inf where not recorded)."""
    groups: dict[float, list[Member]] = {}
    for m in ms:
        groups.setdefault(_H_key(m.H), []).append(m)
    return groups


def _load_colours(ms: Sequence[Member]) -> list[tuple[float, ...]]:
    """A viridis colour per member, by its load's rank."""
    loads = sorted({m.G0 for m in ms})
    cmap = mpl.colormaps["viridis"]
    return [cmap(0.85 * loads.index(m.G0) / max(1, len(loads) - 1)) for m in ms]


def panel_2c(ax: Axes, datasets: Datasets) -> None:
    """Fig. 2c: v, v_x, v_y (c_s) against d / H of one member or a small batch; the onset dashed at onset_d / H."""
    ms = _small_batch(_one_dataset(_run_members(datasets, ("d", "v", "vx", "vy"), "fig2c")))
    for k, m in enumerate(ms):
        colour = COLOURS[k % len(COLOURS)]
        x = m.series("d") / m.H
        for name, style, _ in SPEED_STYLES:
            ax.plot(x, m.series(name), linestyle=style, color=colour, linewidth=1)
        if _finite(m.value("onset_d")):
            ax.axvline(m.value("onset_d") / m.H, color=colour, linestyle="--", linewidth=1)
    handles = [Line2D([], [], color="k", linestyle=style, label=label) for _, style, label in SPEED_STYLES]
    handles.append(Line2D([], [], color="0.4", linestyle="--", label="onset (onset_d / H)"))
    handles += [Line2D([], [], color=COLOURS[k % len(COLOURS)], label=m.label) for k, m in enumerate(ms)]
    ax.legend(handles=handles, fontsize="small")
    ax.set_xlabel("d / H")
    ax.set_ylabel("crack velocity [c_s]")
    ax.set_title(_title(f"Fig. 2c: crack velocity (H = {ms[0].H:.4g} ξ)", ms))


def panel_2d(ax: Axes, datasets: Datasets) -> None:
    """Fig. 2d: amplitude A / ell0 (left axis) and wavelength lambda / ell0 (right) against d / H of the
    oscillating members of one dataset."""
    ms = _run_members(datasets, ("d", "amplitude", "wavelength"), "fig2d")
    ms = [m for m in ms if np.isfinite(m.series("amplitude")).any()]
    if not ms:
        raise MissingData("fig2d needs an oscillating member (amplitude is NaN everywhere: no oscillation onset)")
    ms = [m for m in ms if _finite(m.ell0) and m.ell0 > 0]
    if not ms:
        raise MissingData("fig2d needs ell0_over_xi of the oscillating members")
    ms = _one_dataset(ms)[:MAX_BATCH]
    right = ax.twinx()
    for k, m in enumerate(ms):
        colour = COLOURS[k % len(COLOURS)]
        x = m.series("d") / m.H
        ax.plot(x, m.series("amplitude") / m.ell0, color=colour, linewidth=1.2)
        right.plot(x, m.series("wavelength") / m.ell0, color=colour, linestyle="--", linewidth=1.2)
    handles = [Line2D([], [], color="k", label="A / ℓ0 (left)"),
               Line2D([], [], color="k", linestyle="--", label="λ / ℓ0 (right)")]
    handles += [Line2D([], [], color=COLOURS[k % len(COLOURS)], label=m.label) for k, m in enumerate(ms)]
    ax.legend(handles=handles, fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.13), ncols=3)
    ax.set_xlabel("d / H")
    ax.set_ylabel("A / ℓ0")
    right.set_ylabel("λ / ℓ0")
    ax.set_ylim(bottom=0)
    right.set_ylim(bottom=0)
    ax.set_title(_title(f"Fig. 2d: oscillation amplitude and wavelength (H = {ms[0].H:.4g} ξ)", ms))


def panel_3(ax: Axes, datasets: Datasets) -> None:
    """Fig. 3: v (c_s) against d / H at several loads (the H with the most), c_R and v_c at each onset marked."""
    ms = _run_members(datasets, ("d", "v"), "fig3")
    groups = list(_by_H(ms).values())
    ms = max(groups, key=lambda g: len({m.G0 for m in g if _finite(m.G0)}))
    ms = sorted((m for m in ms if _finite(m.G0)), key=lambda m: (m.G0, m.ell0))
    loads = {m.G0 for m in ms}
    if len(loads) < 2:
        raise MissingData(f"fig3 needs members at >= 2 loads G0_over_Gamma0 on one H (got {len(loads)})")
    with_ell0 = len({m.ell0 for m in ms}) > 1
    for m, colour in zip(ms, _load_colours(ms), strict=True):
        label = f"G0/Γ0 = {m.G0:.3g}" + (f", ℓ0/ξ = {m.ell0:.3g}" if with_ell0 else "")
        ax.plot(m.series("d") / m.H, m.series("v"), color=colour, linewidth=1, label=label)
    onsets = [m for m in ms if _finite(m.value("onset_d")) and _finite(m.value("v_c"))]
    if onsets:
        ax.plot([m.value("onset_d") / m.H for m in onsets], [m.value("v_c") for m in onsets], "o",
                markerfacecolor="none", markeredgecolor="k", label="v_c (oscillation onset)")
    ax.axhline(RAYLEIGH_SPEED, color="k", linestyle="--", linewidth=1, label=f"c_R = {RAYLEIGH_SPEED} c_s")
    ax.set_xlabel("d / H")
    ax.set_ylabel("v [c_s]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small", ncols=2 if len(ms) > 6 else 1)
    ax.set_title(_title(f"Fig. 3: crack speed at several loads (H = {ms[0].H:.4g} ξ)", ms))


def onset_index(m: Member) -> int | None:
    """The sample of the member's oscillation onset (nearest onset_time, else the first with d >= onset_d)."""
    t_on = m.value("onset_time")
    if _finite(t_on):
        return int(np.argmin(np.abs(m.time - t_on)))
    d_on = m.value("onset_d")
    if _finite(d_on):
        hit = np.flatnonzero(m.series("d") >= d_on)
        return int(hit[0]) if hit.size else None
    return None


def onset_G(m: Member, samples: int = ONSET_SAMPLES) -> float:
    """G (Gamma_0) averaged over ``samples`` samples centred on the onset: Gamma(v_c) by the equation of motion
    G = Gamma(v); NaN without an onset."""
    i = onset_index(m)
    return float("nan") if i is None else smoothed_at(m.series("G"), i, samples)


@dataclass(frozen=True)
class WavelengthPoints:
    """The points of Fig. 4a, one per oscillating member."""

    gamma_over_mu: np.ndarray
    """Gamma(v_c) / mu = G(onset) ell0 (xi)."""
    wavelength: np.ndarray
    """wavelength_sat (xi)."""
    wavelength_std: np.ndarray
    """wavelength_sat_std (xi; 0 where not finite)."""
    members: list[Member]


def wavelength_points(datasets: Datasets) -> WavelengthPoints:
    """Fig. 4a's points: wavelength_sat against Gamma(v_c) / mu of the oscillating members (needs >= 2 with
    different ell0_over_xi and G at the onset)."""
    ms = _run_members(datasets, ("G", "wavelength_sat"), "fig4a", need_H=False)
    ms = [m for m in ms if m.regime == "oscillating" and _finite(m.value("wavelength_sat"))]
    gamma = [onset_G(m) * m.ell0 for m in ms]
    keep = [(m, g) for m, g in zip(ms, gamma, strict=True) if _finite(g)]
    ell0s = sorted({m.ell0 for m, _ in keep})
    if len(keep) < 2 or len(ell0s) < 2:
        raise MissingData(f"fig4a needs >= 2 oscillating members with different ell0_over_xi and G at the onset "
                          f"(got {len(keep)}, ell0/xi {', '.join(f'{e:.3g}' for e in ell0s) or 'none'})")
    std = np.array([m.value("wavelength_sat_std") for m, _ in keep])
    return WavelengthPoints(np.array([g for _, g in keep]), np.array([m.value("wavelength_sat") for m, _ in keep]),
                            np.where(np.isfinite(std), std, 0.0), [m for m, _ in keep])


def linear_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line y = slope x + intercept."""
    slope, intercept = np.polyfit(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64), 1)
    return float(slope), float(intercept)


def panel_4a(ax: Axes, datasets: Datasets) -> tuple[float, float]:
    """Fig. 4a: lambda_sat (xi) against Gamma(v_c) / mu (xi) with errorbars and a least-squares line (its slope
    and intercept in the legend); returns (slope, intercept in xi)."""
    pts = wavelength_points(datasets)
    slope, intercept = linear_fit(pts.gamma_over_mu, pts.wavelength)
    keys = np.array([_H_key(m.H) for m in pts.members])
    for k, h in enumerate(sorted(set(keys))):
        sel = keys == h
        ax.errorbar(pts.gamma_over_mu[sel], pts.wavelength[sel], yerr=pts.wavelength_std[sel], fmt="o", capsize=3,
                    color=COLOURS[k % len(COLOURS)], label=f"H = {h:.4g} ξ" if math.isfinite(h) else "H unknown")
    for x, y, m in zip(pts.gamma_over_mu, pts.wavelength, pts.members, strict=True):
        ax.annotate(f"ℓ0/ξ={m.ell0:.3g}", (x, y), textcoords="offset points", xytext=(5, -10), fontsize="x-small")
    xx = np.linspace(0.0, 1.05 * float(pts.gamma_over_mu.max()), 50)
    ax.plot(xx, slope * xx + intercept, "k-", linewidth=1,
            label=f"fit: λ = {slope:.3g} Γ/μ + {intercept:.3g} ξ")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("Γ(v_c) / μ = G(onset) ℓ0 [ξ]")
    ax.set_ylabel("λ_sat [ξ]")
    ax.legend(fontsize="small", loc="upper left")
    ax.set_title(_title("Fig. 4a: oscillation wavelength against Γ(v_c)/μ", pts.members))
    return slope, intercept


def _gamma_inset(ax: Axes, ms: Sequence[Member]) -> bool:
    """Gamma(v) of the runs of ms (fracture_energy: the curve, the members' min-max as a band) in an inset of ax;
    False where no run has G."""
    curves = []
    runs = {id(m.ds): m.ds for m in ms if "G" in m.ds}
    for key, ds in runs.items():
        gam = fracture_energy(ds.isel(member=[m.index for m in ms if id(m.ds) == key]))
        if np.isfinite(gam["Gamma"].values).any():
            curves.append(gam)
    if not curves:
        return False
    inset = ax.inset_axes((0.57, 0.1, 0.4, 0.38))
    for k, gam in enumerate(curves):
        ok = np.isfinite(gam["Gamma"].values)
        v = gam["v"].values[ok]
        colour = COLOURS[k % len(COLOURS)]
        inset.fill_between(v, gam["Gamma_min"].values[ok], gam["Gamma_max"].values[ok], color=colour, alpha=0.3)
        inset.plot(v, gam["Gamma"].values[ok], color=colour, linewidth=1)
    inset.set_xlabel("v [c_s]", fontsize="small")
    inset.set_ylabel("Γ [Γ0]", fontsize="small")
    inset.tick_params(labelsize="x-small")
    return True


def panel_s4(ax: Axes, datasets: Datasets) -> None:
    """Fig. S4: v (c_s) of centred cracks against a / H (crack_length / H) at several loads; inset Gamma(v)."""
    ms = [m for m in members(datasets) if m.centred and np.isfinite(m.series("crack_length")).any()]
    if not ms:
        raise MissingData("figS4 needs a centred crack (geometry centered with the series crack_length)")
    ms = sorted((m for m in ms if _finite(m.H)), key=lambda m: (m.G0, m.ell0))
    if not ms:
        raise MissingData("figS4 needs the global attribute H (xi) of the centred run")
    for m, colour in zip(ms, _load_colours(ms), strict=True):
        n = int(free_samples(m.ds)[m.index])  # up to reached_end: the tips then meet the ends
        ax.plot(m.series("crack_length")[:n] / m.H, m.series("v")[:n], color=colour, linewidth=1,
                label=f"G0/Γ0 = {m.G0:.3g}, H = {m.H:.4g} ξ")
    ax.axhline(RAYLEIGH_SPEED, color="k", linestyle="--", linewidth=1, label=f"c_R = {RAYLEIGH_SPEED} c_s")
    inset = _gamma_inset(ax, ms)
    ax.set_xlabel("a / H (crack length, tip to tip)")
    ax.set_ylabel("v [c_s]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small", loc="upper left")
    title = "Fig. S4: centred cracks" + ("; inset Γ(v) from the J-integral" if inset else " (no G: no Γ(v) inset)")
    ax.set_title(_title(title, ms))


def _representative(ms: Sequence[Member]) -> Member:
    """The first oscillating member of ms, else its first."""
    return next((m for m in ms if m.regime == "oscillating"), ms[0])


def panel_s2(ax: Axes, datasets: Datasets) -> None:
    """Fig. S2: crack paths tip_y against tip_x (xi) for several H (one member per H, its first oscillating one),
    offset vertically."""
    groups = _by_H(_run_members(datasets, ("tip_x", "tip_y"), "figS2"))
    paths = []
    for h in sorted(groups):
        m = _representative(groups[h])
        x, y = m.series("tip_x"), m.series("tip_y")
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.any():
            paths.append((h, m, x[ok], y[ok] - y[ok][0]))
    if len(paths) < 2:
        widths = ", ".join(f"{h:.4g}" for h, *_ in paths) or "none"
        raise MissingData(f"figS2 needs strip or treadmill paths at >= 2 widths H (got H = {widths} ξ)")
    spacing = max(1.0, 1.3 * max(float(np.ptp(y)) for *_, y in paths))
    for k, (h, m, x, y) in enumerate(paths):
        ax.plot(x, y + k * spacing, linewidth=1, label=f"H = {h:.4g} ξ (G0/Γ0={m.G0:.3g}, ℓ0/ξ={m.ell0:.3g})")
    ax.set_xlabel("tip x [ξ]")
    ax.set_ylabel(f"tip y − y(0) + offset [ξ]  (offset {spacing:.3g} ξ per H)")
    ax.legend(fontsize="small")
    ax.set_title(_title("Fig. S2: crack paths for several strip widths H", [m for _, m, *_ in paths]))


def tip_at(m: Member, t: float) -> tuple[float, float]:
    """The member's tip (tip_x, tip_y; xi, material frame) interpolated at time t (tau); NaN without a track."""
    x, y = m.series("tip_x"), m.series("tip_y")
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return float("nan"), float("nan")
    return float(np.interp(t, m.time[ok], x[ok])), float(np.interp(t, m.time[ok], y[ok]))


def _window(coords: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Indices of coords within [lo, hi] (all of them where none is or the bounds are NaN)."""
    sel = np.flatnonzero((coords >= lo) & (coords <= hi))
    return sel if sel.size else np.arange(coords.size)


def zoomed_frame(m: Member, i: int) -> tuple[np.ndarray, np.ndarray, np.ma.MaskedArray, float]:
    """Snapshot i of the member around its tip: deformed_frame of the nodes within the zoom (ZOOM_LENGTH, at most
    H) and the snapshot time (tau)."""
    snap = m.ds[["strain_energy", "phi", "ux", "uy"]].isel(snapshot_time=i, member=m.index)
    t = float(snap["snapshot_time"])
    tip_x, tip_y = tip_at(m, t)
    if "snapshot_window_offset" in m.ds.coords:
        tip_x -= float(m.ds["snapshot_window_offset"].values[i, m.index])
    side = min(ZOOM_LENGTH, m.H) if _finite(m.H) else ZOOM_LENGTH
    sx = _window(snap["x"].values, tip_x - 0.7 * side, tip_x + 0.3 * side)
    sy = _window(snap["y"].values, tip_y - 0.3 * side, tip_y + 0.3 * side)
    stride = max(1, math.ceil(max(sx.size, sy.size) / MAX_POINTS_PER_SIDE))
    return (*deformed_frame(snap.isel(x=sx[::stride], y=sy[::stride])), t)


def figure_2a(datasets: Datasets) -> Figure:
    """Fig. 2a: a row of the first member's strain-energy snapshots (e_strain / mu) in the deformed frame,
    zoomed around the tip (the first dataset with snapshots)."""
    with_snaps = [m for m in members(datasets)
                  if m.index == 0 and "strain_energy" in m.ds and m.ds.sizes.get("snapshot_time", 0) > 0]
    if not with_snaps:
        raise MissingData("fig2a needs snapshots (strain_energy, phi, ux, uy: record them with "
                          "output.snapshot_interval)")
    m = with_snaps[0]
    count = m.ds.sizes["snapshot_time"]
    picks = np.unique(np.linspace(0, count - 1, min(count, SNAPSHOTS_2A)).round().astype(int))
    frames = [zoomed_frame(m, int(i)) for i in picks]
    vmax = max((float(e.max()) for _, _, e, _ in frames if e.count()), default=1.0) or 1.0
    norm = PowerNorm(gamma=0.5, vmin=0.0, vmax=vmax)
    cmap = mpl.colormaps["viridis"].with_extremes(bad="white")
    aspect = float(np.median([np.ptp(Y) / max(float(np.ptp(X)), 1e-9) for X, Y, _, _ in frames]))
    fig = Figure(figsize=(3.6 * len(frames) + 1.2, min(8.0, 3.6 * aspect + 1.4)), layout="constrained")
    axes = fig.subplots(1, len(frames), squeeze=False)[0]
    mesh = None
    for ax, (X, Y, energy, t) in zip(axes, frames, strict=True):
        mesh = deformed_pcolormesh(ax, X, Y, energy, cmap=cmap, norm=norm, rasterized=True)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"t = {t:.4g} τ", fontsize="medium")
        ax.set_xlabel("X = x + u_x [ξ]")
    axes[0].set_ylabel("Y = y + u_y [ξ]")
    fig.colorbar(mesh, ax=list(axes), label="e_strain / μ", shrink=0.85)
    fig.suptitle(_title(f"Fig. 2a: strain energy in the deformed frame around the tip, member {m.label}", [m]))
    return fig


def regime_groups(datasets: Datasets) -> dict[tuple[str, float], list[Member]]:
    """Strip or treadmill members with a regime, G0_over_Gamma0 and ell0_over_xi, by (geometry, H)."""
    ms = [m for m in members(datasets) if not m.centred]
    if not ms:
        raise MissingData("regime_map needs strip or treadmill runs (centred cracks are left out)")
    ms = [m for m in ms if m.regime in REGIMES and _finite(m.G0) and _finite(m.ell0)]
    if not ms:
        raise MissingData("regime_map needs members with a regime, G0_over_Gamma0 and ell0_over_xi")
    groups: dict[tuple[str, float], list[Member]] = {}
    for m in ms:
        groups.setdefault((m.geometry, _H_key(m.H)), []).append(m)
    return dict(sorted(groups.items()))


WANDERED_LABEL = "straight, path wandered"
"""Legend entry of the straight members with ``wandered`` = 1 (hollow markers)."""


def _wandered(m: Member) -> bool:
    return m.regime == "straight" and m.value("wandered") == 1


def regime_handles(wandered: bool = False) -> list[Line2D]:
    """Legend entries of the five regimes, and of the straight members whose path wandered when there are any."""
    handles = [Line2D([], [], linestyle="none", marker=marker, markersize=8, markerfacecolor=colour,
                      markeredgecolor="k", label=word) for word, (colour, marker) in REGIME_STYLE.items()]
    if wandered:
        colour, marker = REGIME_STYLE["straight"]
        handles.append(Line2D([], [], linestyle="none", marker=marker, markersize=8, markerfacecolor="white",
                              markeredgecolor=colour, markeredgewidth=1.5, label=WANDERED_LABEL))
    return handles


def panel_regime_map(ax: Axes, ms: Sequence[Member], title: str) -> None:
    """Regime of each member as a coloured marker at (G0_over_Gamma0, ell0_over_xi), hollow for a straight member
    whose path wandered (``wandered``); members at the same point (seeds) side by side."""
    g0 = np.array([m.G0 for m in ms])
    ell0 = np.array([m.ell0 for m in ms])
    dodge = 0.015 * (float(np.ptp(g0)) or 1.0)
    x = g0.copy()
    for point in set(zip(g0, ell0, strict=True)):
        same = np.flatnonzero((g0 == point[0]) & (ell0 == point[1]))
        x[same] += dodge * (np.arange(same.size) - (same.size - 1) / 2)
    words = np.array([m.regime for m in ms])
    hollow = np.array([_wandered(m) for m in ms])
    for word, (colour, marker) in REGIME_STYLE.items():
        sel = (words == word) & ~hollow
        if sel.any():
            ax.scatter(x[sel], ell0[sel], s=70, c=colour, marker=marker, edgecolors="k", linewidths=0.5, zorder=3)
    if hollow.any():
        colour, marker = REGIME_STYLE["straight"]
        ax.scatter(x[hollow], ell0[hollow], s=70, facecolors="white", marker=marker, edgecolors=colour,
                   linewidths=1.5, zorder=3)
    if ell0.min() > 0 and ell0.max() / ell0.min() > 4:
        ax.set_yscale("log")
    ax.set_yticks(sorted(set(ell0)), [f"{e:.3g}" for e in sorted(set(ell0))])
    ax.yaxis.set_minor_locator(NullLocator())
    ax.margins(0.12)
    ax.grid(alpha=0.3)
    ax.set_xlabel("G0 / Γ0")
    ax.set_ylabel("ℓ0 / ξ")
    ax.set_title(title, fontsize="medium")


def figure_regime_map(datasets: Datasets) -> Figure:
    """The regime map: one panel per H (and geometry) of the strip or treadmill members, a legend of the five
    regimes (and of the straight members whose path wandered, where there are any)."""
    groups = regime_groups(datasets)
    n = len(groups)
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(4.4 * ncols + 1.8, 4.0 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, ((geometry, h), ms) in zip(axes, groups.items(), strict=False):
        where = f"H = {h:.4g} ξ" if math.isfinite(h) else "H unknown"
        panel_regime_map(ax, ms, f"{where} ({geometry}, {len(ms)} member{'' if len(ms) == 1 else 's'})")
    for ax in axes[n:]:
        ax.set_axis_off()
    wandered = any(_wandered(m) for g in groups.values() for m in g)
    fig.legend(handles=regime_handles(wandered), loc="outside right upper", title="regime")
    fig.suptitle(_title("Regime map: crack regime against load and ℓ0", [m for g in groups.values() for m in g]))
    return fig


def regime_table(datasets: Datasets) -> str:
    """Fixed-width table of the regime map's members: H, G0/Gamma0, ell0/xi, regime, regime_v (c_s),
    regime_d (xi), wavelength_sat (xi), path_wander (xi), the sub-threshold mode's wavelength and amplitude
    of a straight member (xi, ``mode_wavelength``, ``mode_amplitude``), the dataset."""
    columns = (("H [xi]", 8), ("G0/Gamma0", 9), ("ell0/xi", 8), ("regime", 11), ("regime_v [c_s]", 14),
               ("regime_d [xi]", 13), ("lambda_sat [xi]", 15), ("wander [xi]", 11), ("mode lambda [xi]", 16),
               ("mode A [xi]", 11), ("member", 6))
    header = " ".join(f"{name:>{width}}" for name, width in columns) + "  dataset"
    lines = [header, "-" * len(header)]
    for ms in regime_groups(datasets).values():
        for m in sorted(ms, key=lambda m: (m.G0, m.ell0)):
            cells = (f"{m.H:.4g}", f"{m.G0:.4g}", f"{m.ell0:.4g}", m.regime, f"{m.value('regime_v'):.4f}",
                     f"{m.value('regime_d'):.2f}", f"{m.value('wavelength_sat'):.2f}",
                     f"{m.value('path_wander'):.3g}", f"{m.value('mode_wavelength'):.2f}",
                     f"{m.value('mode_amplitude'):.2g}", str(m.index))
            lines.append(" ".join(f"{c:>{w}}" for c, (_, w) in zip(cells, columns, strict=True))
                         + f"  {m.source}")
    return "\n".join(lines)


def _single(panel: Callable[[Axes, Datasets], object], size: tuple[float, float]) -> Callable[[Datasets], Figure]:
    """A Figure builder of a one-Axes panel."""
    def build(datasets: Datasets) -> Figure:
        fig = Figure(figsize=size, layout="constrained")
        panel(fig.subplots(), datasets)
        return fig
    return build


FIGURES: dict[str, Callable[[Datasets], Figure]] = {
    "fig2c": _single(panel_2c, (7.5, 5.0)),
    "fig2d": _single(panel_2d, (7.5, 5.0)),
    "fig3": _single(panel_3, (7.5, 5.0)),
    "fig4a": _single(panel_4a, (6.5, 5.0)),
    "figS4": _single(panel_s4, (7.5, 5.0)),
    "figS2": _single(panel_s2, (9.0, 5.0)),
    "fig2a": figure_2a,
    "regime_map": figure_regime_map,
}
"""File stem -> Figure builder, in the order draw_figures draws them."""


def draw_figures(datasets: Datasets, out_dir: str | os.PathLike[str],
                 skipped: dict[str, str] | None = None) -> list[Path]:
    """Write every figure of FIGURES the datasets allow to ``out_dir/<name>.png``; return the paths written.

    A figure the data cannot give is skipped with its reason logged (INFO) and, when ``skipped`` is given,
    stored there by name.
    """
    named = prepare(datasets)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, build in FIGURES.items():
        try:
            fig = build(named)
        except MissingData as e:
            log.info("skipped %s: %s", name, e)
            if skipped is not None:
                skipped[name] = str(e)
            continue
        path = out / f"{name}.png"
        fig.savefig(path, dpi=DPI)
        written.append(path)
    return written
