"""The broken band behind a crack tip: how wide it is and how far damage reaches off the path, by distance behind
the tip.

A fast crack in these strips breaks its band a second time some way behind the tip (docs/numerics.md, "Where the
energy goes"), and at the paper's sizes the widening grows for ~1500 tau before the path starts to oscillate, with
side branches at the onset (docs/reproducing.md). The series show it only as the window's surface energy; this
reads it off a field snapshot (a run.nc snapshot or a checkpoint's phi).

For each node column behind the tip: the broken length (the number of nodes with phi < 1/2, times Delta; 1.26 xi
for the band of a steady crack on Delta = 0.21 xi) and the broken span (half the distance between the highest and
lowest broken node: width/2 for one band, much more with a side branch). Columns are binned by the distance behind
the tip ``behind = tip_x - x`` (xi); per bin the median broken length and the largest span. xarray in and out.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import xarray as xr

from torchfrac.derived import GAMMA0_OVER_ECXI

BROKEN = 0.5
"""phi below which a node counts as broken (the tip and branch diagnostics' level)."""


def band_profile(phi: xr.DataArray, tip_x: float, bin_xi: float = 10.0, behind_max: float | None = None,
                 threshold: float = BROKEN) -> xr.Dataset:
    """The band behind the tip at ``tip_x`` (xi, the frame of ``phi``'s x) of one phi field (dims ``y``, ``x``,
    coordinates in xi), in bins of ``bin_xi`` xi of the distance behind the tip up to ``behind_max`` (default:
    the field's left edge). Returns ``band_width`` and ``band_span`` (xi) on ``behind`` (the bins' centres, xi)."""
    if set(phi.dims) != {"y", "x"}:
        raise ValueError(f"band_profile: phi must have dims (y, x), got {phi.dims}")
    if not bin_xi > 0:
        raise ValueError(f"band_profile: bin_xi={bin_xi} must be positive")
    phi = phi.transpose("y", "x")
    x = np.asarray(phi["x"].values, dtype=np.float64)
    y = np.asarray(phi["y"].values, dtype=np.float64)
    dy = float(np.median(np.diff(y))) if y.size > 1 else 1.0
    broken = np.asarray(phi.values) < threshold
    length = broken.sum(axis=0) * dy
    hi = np.where(broken, y[:, None], -np.inf).max(axis=0)
    lo = np.where(broken, y[:, None], np.inf).min(axis=0)
    span = np.where(broken.any(axis=0), (hi - lo + dy) / 2, 0.0)
    behind = tip_x - x
    top = float(behind.max()) if behind_max is None else float(behind_max)
    edges = np.arange(0.0, top + bin_xi, bin_xi)
    centres, width, reach = [], [], []
    for a, b in itertools.pairwise(edges):
        cols = (behind >= a) & (behind < b)
        if not cols.any():
            continue
        centres.append((a + b) / 2)
        width.append(float(np.median(length[cols])))
        reach.append(float(span[cols].max()))
    def xi(long_name: str) -> dict[str, str]:
        return {"units": "1", "units_scale": "xi", "long_name": f"{long_name}, in units of xi"}

    return xr.Dataset(
        {"band_width": ("behind", np.array(width),
                        xi(f"broken length of a node column (phi < {threshold:g}), median over the bin")),
         "band_span": ("behind", np.array(reach),
                       xi("half the y-span of a node column's broken nodes, largest in the bin"))},
        coords={"behind": ("behind", np.array(centres), xi("distance behind the crack tip, bin centre"))},
        attrs={"bin_xi": bin_xi, "tip_x": tip_x, "threshold": threshold})


def tip_at(ds: xr.Dataset, member: int, t: float, phi: xr.DataArray) -> float:
    """The tip's x (xi, material frame) at time ``t``: from the run's series (tip_x) where the file has them, else
    (a snapshot stream, run.snapshots.partial.nc, holds no series) the most advanced broken node of ``phi``."""
    if "tip_x" in ds and "time" in ds.dims:
        tip = ds["tip_x"].isel(member=member).values
        ok = np.isfinite(tip)
        if ok.any():
            return float(np.interp(t, ds["time"].values[ok], tip[ok]))
    broken = (phi.values < BROKEN).any(axis=phi.dims.index("y"))
    return float(phi["x"].values[broken].max()) if broken.any() else float("nan")


def snapshot_fields(ds: xr.Dataset, member: int = 0, name: str = "phi") -> list[tuple[float, float, xr.DataArray]]:
    """``(t, tip_x, field)`` of every field snapshot of one member (a run.nc or a snapshot stream) of the snapshot
    variable ``name`` (phi, uy, ...): t in tau, the tip's x and the field's x coordinate in the material frame
    (xi; the window offset added: ``snapshot_window_offset`` of a run.nc, ``window_offset`` of a stream)."""
    if "phi" not in ds or name not in ds or "snapshot_time" not in ds.dims:
        raise ValueError(f"the dataset has no field snapshots of phi and {name} (output.snapshot_interval)")
    offset = next((ds[n] for n in ("snapshot_window_offset", "window_offset")
                   if n in ds and ds[n].dims == ("snapshot_time", "member")), None)
    out = []
    for k, ts in enumerate(ds["snapshot_time"].values):
        shift = 0.0 if offset is None else float(offset.values[k, member])

        def placed(var: str, k: int = k, shift: float = shift) -> xr.DataArray:
            snap = ds[var].isel(snapshot_time=k, member=member)
            return snap.assign_coords(x=("x", snap["x"].values + shift))

        field = placed(name).load()
        out.append((float(ts), tip_at(ds, member, float(ts), field if name == "phi" else placed("phi")), field))
    return out


OPENING_GAUGE = 5.0
"""Half the height (xi) across which :func:`opening_profile` reads the crack's opening: above the widest band
(~3 xi) and far inside the strip (H/2 >= 53 xi)."""


def opening_profile(uy: xr.DataArray, tip_x: float, gauge: float = OPENING_GAUGE) -> xr.DataArray:
    """The crack's opening uy(y = +gauge) - uy(y = -gauge) (xi) of one displacement field ``uy`` (dims ``y``,
    ``x``, coordinates in xi, x in the frame of ``tip_x``), on ``behind`` = tip_x - x (xi) for the node columns
    behind the tip, nearest first. Far behind a crack between fixed grips it tends to eps_yy H, the grips'
    separation less the strip's height (the halves relaxed)."""
    if set(uy.dims) != {"y", "x"}:
        raise ValueError(f"opening_profile: uy must have dims (y, x), got {uy.dims}")
    uy = uy.transpose("y", "x")
    y = np.asarray(uy["y"].values, dtype=np.float64)
    if not (y.min() < -gauge and gauge < y.max()):
        raise ValueError(f"opening_profile: the gauge +-{gauge:g} xi is outside the field's y range")
    top, bottom = int(np.argmin(np.abs(y - gauge))), int(np.argmin(np.abs(y + gauge)))
    values = np.asarray(uy.values, dtype=np.float64)
    behind = tip_x - np.asarray(uy["x"].values, dtype=np.float64)
    keep = np.flatnonzero(behind >= 0)
    keep = keep[np.argsort(behind[keep])]
    xi = {"units": "1", "units_scale": "xi"}
    return xr.DataArray(values[top, keep] - values[bottom, keep], dims="behind", name="opening",
                        coords={"behind": ("behind", behind[keep], {**xi, "long_name": "distance behind the crack "
                                                                         "tip, in units of xi"})},
                        attrs={**xi, "long_name": f"crack opening uy(+{gauge:g} xi) - uy(-{gauge:g} xi), in units "
                                                  "of xi", "gauge": gauge})


def static_opening(ds: xr.Dataset, member: int = 0) -> float:
    """eps_yy H (xi), the relaxed halves' opening that :func:`snapshot_openings` measures the overshoot against:
    from the run's ``eps_yy`` and ``H``, else (a raw snapshot stream, which has neither) from the stored config's
    load, ell0/xi and material and the field's height (y extent, the grid's H), as the build computes it; NaN
    where the config has no single member's values (a batch's lists) or none is stored."""
    if "eps_yy" in ds.variables and ds.attrs.get("H") is not None:
        return float(ds["eps_yy"].values[member]) * float(ds.attrs["H"])
    import yaml

    try:
        cfg = yaml.safe_load(str(ds.attrs.get("config", "")))
        mat, G0 = cfg["material"], cfg["load"]["G0_over_Gamma0"]
        ell0 = mat["ell0_over_xi"]
        y = np.asarray(ds["y"].values, dtype=np.float64)
    except (yaml.YAMLError, KeyError, TypeError):
        return math.nan
    if isinstance(G0, list) or isinstance(ell0, list) or y.size < 2:
        return math.nan
    from torchfrac.geometry.loading import background_strain

    H = float(y.max() - y.min())
    return background_strain(float(G0), float(ell0), H, str(mat.get("elasticity", "neo_hookean")),
                             float(mat.get("J_min", 0.2))) * H


def snapshot_opening_profiles(ds: xr.Dataset, member: int = 0,
                              gauge: float = OPENING_GAUGE) -> list[tuple[float, xr.DataArray]]:
    """``(t, opening profile)`` of every uy snapshot of one member (:func:`opening_profile` behind the tip of
    :func:`snapshot_fields`): t in tau, the profile in xi."""
    return [(t, opening_profile(uy, tip, gauge)) for t, tip, uy in snapshot_fields(ds, member, "uy")]


def snapshot_openings(ds: xr.Dataset, member: int = 0, gauge: float = OPENING_GAUGE,
                      profiles: list[tuple[float, xr.DataArray]] | None = None) -> xr.Dataset:
    """Per field snapshot of one member (uy snapshots, :func:`snapshot_fields`): the largest opening behind the
    tip (``peak_opening``, xi, :func:`opening_profile`), its distance behind the tip (``peak_behind``, xi) and
    ``overshoot`` = peak_opening / (eps_yy H): 1 where the faces stand at the relaxed halves' separation, 2 for
    the undamped ringing of halves released at once (eps_yy H: :func:`static_opening`). On ``snapshot_time``
    (tau). ``profiles``: those :func:`snapshot_opening_profiles` gave already (the fields are read once)."""
    static = static_opening(ds, member)
    peak, where = [], []
    for _, op in (profiles if profiles is not None else snapshot_opening_profiles(ds, member, gauge)):
        i = int(np.argmax(op.values))
        peak.append(float(op.values[i]))
        where.append(float(op["behind"].values[i]))

    def var(values: list[float], unit: str, long_name: str):
        return ("snapshot_time", np.array(values), {"units": "1", "units_scale": unit,
                                                    "long_name": f"{long_name}, in units of {unit}"})

    return xr.Dataset(
        {"peak_opening": var(peak, "xi", f"largest crack opening across +-{gauge:g} xi behind the tip"),
         "peak_behind": var(where, "xi", "distance behind the tip of the largest opening"),
         "overshoot": ("snapshot_time", np.array(peak) / static,
                       {"units": "1", "long_name": "largest opening over eps_yy H (the relaxed halves' opening)"})},
        coords={"snapshot_time": ds["snapshot_time"].values}, attrs={"gauge": gauge, "static_opening": static})


def snapshot_profiles(ds: xr.Dataset, member: int = 0, bin_xi: float = 10.0,
                      behind_max: float | None = None) -> xr.Dataset:
    """:func:`band_profile` of every field snapshot of one member (:func:`snapshot_fields`). Returns
    ``band_width``, ``band_span`` on (``snapshot_time``, ``behind``)."""
    out = [band_profile(phi, tip, bin_xi, behind_max) for _, tip, phi in snapshot_fields(ds, member)]
    behind = max((p["behind"].values for p in out), key=len)
    out = [p.reindex(behind=behind) for p in out]
    return xr.concat(out, dim=xr.DataArray(ds["snapshot_time"].values, dims="snapshot_time", attrs={
        "units": "1", "units_scale": "tau", "long_name": "simulated time of snapshot, in units of tau"}))


WIDENING_RISE = 0.05
"""Rise of :func:`band_energy` above its early level (Gamma_0 per unit length) that dates the band's widening."""


def band_energy(ds: xr.Dataset) -> xr.DataArray:
    """The window's surface energy per unit length of the crack in it, in Gamma_0 (member, time): in a treadmill
    the crack fills ``tip_window`` x W of the window, and one band on Delta = 0.21 xi keeps 1.02-1.05 Gamma_0 per
    unit length, so a rise is the band widening a second time or branching off the path. NaN where the run is not
    a treadmill (its crack length in the window is not fixed)."""
    S = ds["surface_energy"]
    length = float(ds.attrs.get("tip_window", np.nan)) * float(ds.attrs.get("W", np.nan))
    if ds.attrs.get("geometry") != "treadmill" or not length > 0:
        length = np.nan
    out = S / (GAMMA0_OVER_ECXI * length)
    out.attrs = {"units": "1", "units_scale": "Gamma_0",
                 "long_name": "surface energy of the window per unit length of the crack in it, in units of Gamma_0"}
    return out


def widening(ds: xr.Dataset, rise: float = WIDENING_RISE) -> xr.Dataset:
    """Per member: ``band_early`` (the median of :func:`band_energy` over the run's first quarter), ``band_max``,
    and the first time (tau) and crack length d (xi) at which it exceeds the early level by ``rise``
    (``widening_time``, ``widening_d``; NaN where it never does)."""
    e = band_energy(ds).transpose("member", "time").values
    t = ds["time"].values
    d = ds["d"].transpose("member", "time").values
    early, top, when, where = [], [], [], []
    for k in range(e.shape[0]):
        ok = np.isfinite(e[k])
        first = ok & (np.arange(t.size) < max(1, t.size // 4))
        base = float(np.median(e[k][first])) if first.any() else np.nan
        above = np.flatnonzero(ok & (e[k] > base + rise))
        early.append(base)
        top.append(float(np.nanmax(e[k])) if ok.any() else np.nan)
        when.append(float(t[above[0]]) if above.size else np.nan)
        where.append(float(d[k][above[0]]) if above.size else np.nan)

    def var(values: list[float], scale: str, long_name: str):
        return ("member", np.array(values), {"units": "1", "units_scale": scale,
                                             "long_name": f"{long_name}, in units of {scale}"})

    return xr.Dataset({
        "band_early": var(early, "Gamma_0", "band surface energy per unit length over the run's first quarter"),
        "band_max": var(top, "Gamma_0", "largest band surface energy per unit length"),
        "widening_time": var(when, "tau", "first time the band's surface energy per unit length exceeds its "
                             f"early level by {rise:g} Gamma_0"),
        "widening_d": var(where, "xi", "crack length at widening_time")},
        coords={"member": ds["member"].values} if "member" in ds.coords else None, attrs={"rise": rise})
