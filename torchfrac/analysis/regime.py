"""The regime of each member's crack: arrested, straight, oscillating, tip_split or diverged.

:func:`regime` decides it per member with the precedence tip_split > oscillating > diverged > arrested >
straight, where a split or an onset counts only if it came before the divergence, and says where it was decided
(``regime_d`` in xi, ``regime_time`` in tau, ``regime_v`` in c_s, v averaged over ``v_samples`` samples):

- **diverged**: some sample has ``status`` diverged, or ``diverged_time`` is finite, and the crack had neither
  split nor started to oscillate before; decided at the divergence: its time, and d and v of the last finite
  sample before it. A member that split or oscillated first keeps that regime (the physics was decided before
  the numerics failed, as when a branch later runs into the strip's grip) and has ``diverged_later`` = 1; look
  at its ``energy_error`` up to ``regime_time`` before trusting it.
- **tip_split**: ``status`` tip_split (value 4 of the solver's flags, read from ``flag_meanings``), or
  ``branches`` (broken branches crossing a column behind the tip) >= 2 on ``split_samples`` (2)
  consecutive samples, so that a one-sample glitch is no split; decided at the first such sample, with v
  averaged over the ``v_samples`` samples ending there (before the solver's tracker settles on one branch
  it may jump between them, a spurious speed of several c_s). A member
  that split is never called oscillating; ``oscillated_before_split`` says whether its path had an
  oscillation onset (:func:`torchfrac.analysis.oscillations`, measured on the samples before the split) first.
- **oscillating**: an oscillation onset; decided there (``onset_d``, ``onset_time``, ``v_c``).
- **arrested**: the final ``status`` is arrested, or the tip never got ``min_travel`` (1 xi) away from its
  first position; decided at the first sample from which the tip stays within ``min_travel`` of its final
  position (where it stopped; the solver flags arrest only ``time.arrest_time`` later).
- **straight**: anything else; decided at the last finite sample.

"straight" means only that the path had no oscillation onset: a path may wander sideways without 4 half-cycles
of 0.2 xi in a row. Every member therefore also gets ``path_wander`` (xi), the largest distance of its path from
its starting line, and ``path_wander_d`` (xi), the path length d where it was reached: tip_y smoothed over
``smooth`` (1 xi) of d as for the extrema (:func:`torchfrac.analysis.oscillations`), minus its value at the first
sample, over the samples the oscillation analysis uses (before a split or divergence) in which the crack ran
free (before it reached the strip's end). ``wandered`` = 1 marks a straight member whose ``path_wander`` reached
``wander_threshold`` (0.2 xi, the onset's smallest amplitude): its path left the line although it did not
oscillate regularly.

Only numpy and xarray.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from torchfrac.analysis._flags import (
    attrs,
    flag_attrs,
    member_series,
    smoothed_at,
    status_array,
    status_codes,
)
from torchfrac.analysis.oscillations import analysis_end, free_end, oscillations, smooth_along
from torchfrac.derived import trailing_mean

REGIMES: tuple[str, ...] = ("arrested", "straight", "oscillating", "tip_split", "diverged")
"""Regime words by their int8 code in ``regime``."""

ARRESTED, STRAIGHT, OSCILLATING, TIP_SPLIT, DIVERGED = range(len(REGIMES))


def arrest_sample(x: np.ndarray, y: np.ndarray, min_travel: float) -> tuple[int | None, bool]:
    """(first sample from which the tip stays within min_travel (xi) of its final position, whether it never got
    min_travel away from its first position), over the finite samples; (None, False) without any."""
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if ok.size == 0:
        return None, False
    xs, ys = x[ok], y[ok]
    far = np.hypot(xs - xs[-1], ys - ys[-1]) >= min_travel
    stop = int(ok[np.flatnonzero(far)[-1] + 1]) if far.any() else int(ok[0])
    moved = bool((np.hypot(xs - xs[0], ys - ys[0]) >= min_travel).any())
    return stop, not moved


def path_wander(y: np.ndarray, d: np.ndarray, end: int, smooth: float = 1.0) -> tuple[float, int | None]:
    """(largest |s - s_0| (xi) of the path's tip_y smoothed over ``smooth`` xi of path length d, s_0 its first
    value, over the finite samples before ``end``; the sample where it is reached), (NaN, None) without any."""
    idx = np.flatnonzero(np.isfinite(y) & np.isfinite(d) & (np.arange(y.size) < end))
    if idx.size == 0:
        return float("nan"), None
    s = smooth_along(y[idx], d[idx], smooth)
    dev = np.abs(s - s[0])
    k = int(np.argmax(dev))
    return float(dev[k]), int(idx[k])


def _last_finite(values: np.ndarray, before: int) -> int | None:
    ok = np.flatnonzero(np.isfinite(values[:before]))
    return int(ok[-1]) if ok.size else None


def regime(ds: xr.Dataset, osc: xr.Dataset | None = None, min_travel: float = 1.0, split_samples: int = 2,
           v_samples: int = 5, smooth: float = 1.0, wander_threshold: float = 0.2) -> xr.Dataset:
    """Regime of every member and where it was decided (module doc).

    ``osc``: the result of :func:`oscillations` on ds (computed with its defaults when not given). Returns a
    Dataset with per member ``regime`` (int8 flags, REGIMES), ``regime_name`` (the word, fixed-width bytes),
    ``regime_d`` (xi), ``regime_time`` (tau), ``regime_v`` (c_s), ``path_wander``, ``path_wander_d`` (xi),
    ``oscillated_before_split``, ``diverged_later`` and ``wandered`` (int8, 0/1).
    """
    osc = oscillations(ds, split_samples=split_samples) if osc is None else osc
    t = np.asarray(ds["time"].values, dtype=np.float64)
    x, y, d, v = (member_series(ds, name) for name in ("tip_x", "tip_y", "d", "v"))
    status = status_array(ds)
    arrested_code = status_codes(ds).get("arrested")
    div_t = np.asarray(ds["diverged_time"].values, dtype=np.float64) if "diverged_time" in ds \
        else np.full(ds.sizes["member"], np.nan)
    _, split, div = analysis_end(ds, split_samples)
    end = free_end(ds, split_samples)
    nm = ds.sizes["member"]
    code = np.full(nm, STRAIGHT, dtype=np.int8)
    where_d, where_t, where_v = (np.full(nm, np.nan) for _ in range(3))
    before = np.zeros(nm, dtype=np.int8)
    later = np.zeros(nm, dtype=np.int8)
    wander, wander_d = np.full(nm, np.nan), np.full(nm, np.nan)

    def at(m: int, i: int | None) -> tuple[float, float, float]:
        if i is None:
            return float("nan"), float("nan"), float("nan")
        return float(d[m, i]), float(t[i]), smoothed_at(v[m], i, v_samples)

    for m in range(nm):
        onset = float(osc["onset_d"].values[m])
        stop, still = arrest_sample(x[m], y[m], min_travel)
        final_arrested = t.size > 0 and arrested_code is not None and status[m, -1] == arrested_code
        div_time = div_t[m] if np.isfinite(div_t[m]) else (t[div[m]] if 0 <= div[m] < t.size else np.nan)
        split_first = split[m] >= 0 and (div[m] < 0 or split[m] < div[m])
        onset_first = np.isfinite(onset) and (div[m] < 0 or float(osc["onset_time"].values[m]) < div_time)
        if split_first:
            code[m] = TIP_SPLIT
            where_d[m], where_t[m], _ = at(m, int(split[m]))
            where_v[m] = trailing_mean(v[m], int(split[m]), v_samples)
        elif onset_first:
            code[m] = OSCILLATING
            where_d[m], where_t[m], where_v[m] = onset, float(osc["onset_time"].values[m]), float(osc["v_c"].values[m])
        elif div[m] >= 0:
            code[m] = DIVERGED
            where_d[m], _, where_v[m] = at(m, _last_finite(d[m], int(div[m])))
            where_t[m] = div_time
        elif final_arrested or still:
            code[m] = ARRESTED
            where_d[m], where_t[m], where_v[m] = at(m, stop)
        else:
            where_d[m], where_t[m], where_v[m] = at(m, _last_finite(d[m], t.size))
        before[m] = split[m] >= 0 and np.isfinite(onset)
        later[m] = div[m] >= 0 and code[m] != DIVERGED
        wander[m], i_w = path_wander(y[m], d[m], int(end[m]), smooth)
        wander_d[m] = np.nan if i_w is None else d[m, i_w]
    wandered = ((code == STRAIGHT) & (np.nan_to_num(wander) >= wander_threshold)).astype(np.int8)
    names = np.array([REGIMES[c] for c in code], dtype=f"S{max(map(len, REGIMES))}")
    data = {
        "regime": ("member", code, flag_attrs(
            "crack regime (precedence tip_split > oscillating > diverged > arrested > straight; a split or onset "
            "counts if it came before the divergence)", REGIMES)),
        "regime_name": ("member", names, attrs("1", "crack regime, the word of regime")),
        "regime_d": ("member", where_d, attrs(
            "xi", "path length d where the regime was decided (onset, split, divergence, arrest, last sample)")),
        "regime_time": ("member", where_t, attrs("tau", "time at which the regime was decided")),
        "regime_v": ("member", where_v, attrs(
            "c_s", f"crack speed where the regime was decided (mean of v over {v_samples} samples)")),
        "path_wander": ("member", wander, attrs(
            "xi", f"largest distance of the path (tip_y smoothed over {smooth} xi of d) from its starting line, "
                  "before a split, divergence or the strip's end")),
        "path_wander_d": ("member", wander_d, attrs("xi", "path length d where path_wander was reached")),
        "wandered": ("member", wandered, flag_attrs(
            f"a straight member whose path_wander reached {wander_threshold} xi (the path left its line without "
            "a regular oscillation)", ("no", "yes"))),
        "oscillated_before_split": ("member", before, flag_attrs(
            "the path had an oscillation onset before its tip split (0 where it did not split)", ("no", "yes"))),
        "diverged_later": ("member", later, flag_attrs(
            "the member diverged after its regime (tip_split or oscillating) was decided", ("no", "yes"))),
    }
    coords = {name: c for name, c in ds.coords.items() if c.dims == ("member",)}
    return xr.Dataset(data, coords=coords, attrs={
        "title": "crack regime (torchfrac.analysis.regime)", "min_travel": min_travel,
        "split_samples": split_samples, "v_samples": v_samples, "smooth": smooth,
        "wander_threshold": wander_threshold})


def analyse_run(ds: xr.Dataset, min_travel: float = 1.0, split_samples: int = 2,
                **oscillation_kw: Any) -> xr.Dataset:
    """ds with the variables of :func:`oscillations` and :func:`regime` added (same names), ready for NetCDF.

    ``oscillation_kw`` go to :func:`oscillations`; the parameters of both are recorded as global attributes
    ``oscillations_*`` and ``regime_*``.
    """
    osc = oscillations(ds, split_samples=split_samples, **oscillation_kw)
    reg = regime(ds, osc, min_travel=min_travel, split_samples=split_samples,
                 smooth=oscillation_kw.get("smooth", 1.0))
    out = ds.assign({name: osc[name] for name in osc.data_vars}).assign({name: reg[name] for name in reg.data_vars})
    for prefix, part in (("oscillations", osc), ("regime", reg)):
        out.attrs.update({f"{prefix}_{k}": val for k, val in part.attrs.items() if k != "title"})
    return out


def analyse_until(ds: xr.Dataset, t_max: float, **analysis_kw: Any) -> xr.Dataset:
    """ds cut to its samples at t <= t_max (tau) and analysed again (:func:`analyse_run`), so that runs of
    different lengths are judged on one window: the stored analysis variables are replaced, a divergence after
    t_max is forgotten (``diverged_time`` NaN) and ``final_status`` is the status at the last sample kept.
    A dataset that ends by t_max is returned analysed as it is."""
    cut = ds.isel(time=np.asarray(ds["time"].values) <= t_max + 1e-9)
    if "diverged_time" in cut:
        late = np.asarray(cut["diverged_time"].values, dtype=np.float64) > t_max + 1e-9
        cut["diverged_time"] = cut["diverged_time"].copy(data=np.where(late, np.nan, cut["diverged_time"].values))
    if "final_status" in cut and "status" in cut and cut.sizes["time"]:
        cut["final_status"] = cut["final_status"].copy(data=cut["status"].isel(time=-1).values)
    out = analyse_run(cut, **analysis_kw)
    out.attrs["analysed_until"] = f"{t_max:g} tau"
    return out
