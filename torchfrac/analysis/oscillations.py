"""Path oscillations of a crack (Chen, Bouchbinder & Karma 2017, Fig. 2): onset, amplitude and wavelength of y(x).

Above a critical speed the crack's path y(x) becomes a sinusoid whose amplitude grows roughly exponentially
from the tracker's noise and then saturates (amplitude A a few xi, about a tenth of the wavelength lambda).
:func:`oscillations` measures it per member from the tip track ``tip_x``, ``tip_y`` (xi, material frame),
``d`` (xi, path length), ``v`` (c_s) and ``time`` (tau), in these steps.

1. **Samples.** The finite samples before the member diverged (``status`` diverged or ``diverged_time``)
   and before its tip split (``status`` tip_split, or ``branches`` >= 2 on ``split_samples`` consecutive
   samples): after a split tip_y may jump between the branches.
2. **Smoothing.** tip_y is averaged over a window of ``smooth`` xi of path length d around each sample
   (a 1 xi boxcar lowers a 30 xi sinusoid by 0.2 %), only to find the extrema.
3. **Extrema.** A zigzag filter on the smoothed tip_y: alternating maxima and minima, each reached by a rise
   and left by a fall (or the reverse) of at least the prominence ``prominence`` (default
   max(0.05 xi, 4 sigma), sigma the sample noise of tip_y estimated from its second differences), so that
   tracker jitter makes no extrema. Each extremum is then located by a least-squares parabola y(x) through
   the raw samples within ``fit_fraction`` (0.25) of the distance to its nearer neighbouring extremum
   (about lambda / 8): its vertex (x_k, y_k), unbiased by the noise (the smoothed maximum of a noisy crest is
   not); where the fit fails (too few samples, wrong curvature, vertex outside the window) the smoothed
   sample is kept.
4. **Amplitude** of extremum k: a_k = |y_k - b_k| / 2, with b_k the straight line through the two nearest
   extrema of the opposite kind, evaluated at x_k (interpolated between the neighbours on both sides, or
   extrapolated from the two on one side at the ends of the sequence). For a sinusoid that is its
   amplitude; the line removes a slow drift of the path (linear over a wavelength) without a wavelength
   to choose, which a running mean would need (a running mean over anything but a whole number of
   wavelengths leaks part of the sinusoid into the baseline). The amplitude of the half-cycle between
   extrema k and k+1 is (a_k + a_{k+1}) / 2: its half peak-to-peak with the drift removed.
5. **Wavelength**, crest to crest: lambda = x_{k+2} - x_k (in tip_x) between successive extrema of the same
   kind; a half-cycle gets the mean of the (one or two) such distances spanning it. Twice the distance
   between opposite extrema is not used: a drift or a skewed path shifts maxima and minima opposite ways,
   so that half-cycles alternate short and long, while crest-to-crest distances are unaffected.
6. **Onset**: the first extremum k0 from which at least ``min_half_cycles`` (4) consecutive half-cycles have
   amplitudes >= ``onset_threshold`` = max(``min_amplitude``, ``onset_fraction`` * A_ref), with
   ``min_amplitude`` = 0.2 xi (well above tracker noise, 0.01-0.05 xi), ``onset_fraction`` = 0.1 and A_ref
   the median amplitude of the last 2 ``n_sat`` half-cycles. The growing envelope therefore crosses the
   threshold within about a half-cycle of the onset; ``onset_d`` = d at extremum k0, ``onset_time`` its
   time, ``onset_d_err`` and ``onset_time_err`` = the path length and the time to the next extremum (half a
   wavelength, half a period), ``v_c`` = v averaged over ``v_samples`` (5) samples centred there and
   ``v_c_err`` = the standard deviation of v over the samples of that half-cycle (the onset extremum to the
   next, both included): how much the speed varies within the onset's uncertainty.
7. **Saturation**: ``amplitude_sat`` and ``wavelength_sat`` are means over the last ``n_sat`` (3) full cycles
   (non-overlapping, from extrema k to k+2, ending at the last extremum, after the onset), with the
   standard deviations over those cycles (``*_sat_std``); a cycle's amplitude is the mean of its two
   half-cycles'. ``n_cycles`` counts the full cycles from the onset to the last extremum.

8. **Sub-threshold mode** (members without an onset only): a straight crack may carry a steady, regular path
   oscillation far below the onset's 0.2 xi (a strip mode, the linear instability's precursor). The extrema
   are found again with the prominence of the noise alone, ``mode_prominence`` = max(4 sigma,
   ``MODE_PROMINENCE_FLOOR`` = 1e-3 xi), and the last ``n_sat`` full cycles give ``mode_amplitude`` and
   ``mode_wavelength`` (with ``*_std``) as in 7, reported only where there are ``n_sat`` such cycles and
   they are regular: the crest-to-crest distances' relative standard deviation is at most
   ``mode_coherence`` (0.15). Noise alone gives extrema at irregular distances (relative spread about 0.5)
   and so NaN.

Per sample, ``amplitude`` and ``wavelength`` hold their half-cycle's values on the samples from each
extremum (included) to the next (excluded), from the onset on; NaN before the onset and after the last
extremum. A member without an onset gets NaN everywhere and ``n_cycles`` = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from torchfrac.analysis._flags import (
    attrs,
    diverged_index,
    first_run,
    free_samples,
    member_series,
    smoothed_at,
    split_index,
    status_array,
    status_codes,
)

PROMINENCE_FLOOR = 0.05
"""Smallest default prominence of an extremum (xi)."""

MODE_PROMINENCE_FLOOR = 1e-3
"""Smallest prominence of an extremum of the sub-threshold mode (xi): a symmetric path (tip_y = 0 to round-off)
makes none."""


def noise_std(y: np.ndarray) -> float:
    """Sample noise of a smooth series y (its units), robustly from the median of |second difference|."""
    if y.size < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(np.diff(y, 2))) / np.sqrt(6.0))


def smooth_along(y: np.ndarray, d: np.ndarray, width: float) -> np.ndarray:
    """y averaged over the samples within width / 2 of path length d (xi) of each sample (a boxcar in d)."""
    if width <= 0 or y.size == 0:
        return y.copy()
    d = np.maximum.accumulate(d)
    lo = np.searchsorted(d, d - width / 2, side="left")
    hi = np.searchsorted(d, d + width / 2, side="right")
    c = np.concatenate([[0.0], np.cumsum(y)])
    return (c[hi] - c[lo]) / (hi - lo)


def find_extrema(s: np.ndarray, prominence: float) -> np.ndarray:
    """Indices of alternating extrema of s (zigzag): each rises and falls by >= prominence on its two sides."""
    ext: list[int] = []
    trend, hi, lo, cand = 0, 0, 0, 0
    for i in range(1, s.size):
        if trend == 0:
            hi = i if s[i] > s[hi] else hi
            lo = i if s[i] < s[lo] else lo
            if s[hi] - s[lo] >= prominence:  # the first swing: its start is no extremum (nothing before it)
                trend, cand = (1, hi) if lo < hi else (-1, lo)
        elif trend == 1:
            if s[i] > s[cand]:
                cand = i
            elif s[cand] - s[i] >= prominence:
                ext.append(cand)
                trend, cand = -1, i
        else:
            if s[i] < s[cand]:
                cand = i
            elif s[i] - s[cand] >= prominence:
                ext.append(cand)
                trend, cand = 1, i
    return np.asarray(ext, dtype=np.int64)


def refine_extrema(x: np.ndarray, y: np.ndarray, s: np.ndarray, ext: np.ndarray,
                   fit_fraction: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Positions x_k and values y_k (xi) of the extrema: vertex of a parabola y(x) through the raw samples within
    ``fit_fraction`` of the distance to the nearer neighbouring extremum; the smoothed sample where that fails."""
    xe, ye = x[ext].astype(np.float64), s[ext].astype(np.float64)
    if ext.size < 2:
        return xe, ye
    gaps = np.abs(np.diff(xe))
    nearer = np.minimum(np.concatenate([[np.inf], gaps]), np.concatenate([gaps, [np.inf]]))
    for k, i in enumerate(ext):
        w = fit_fraction * nearer[k]
        sel = np.abs(x - x[i]) <= w
        if sel.sum() < 5:
            continue
        c2, c1, c0 = np.polyfit(x[sel] - x[i], y[sel], 2)
        is_max = s[i] > s[ext[k + 1] if k + 1 < ext.size else ext[k - 1]]
        if c2 == 0 or (c2 < 0) != is_max:
            continue
        xv = -c1 / (2 * c2)
        if abs(xv) <= w:
            xe[k], ye[k] = x[i] + xv, c0 - c1 * c1 / (4 * c2)
    return xe, ye


def extremum_amplitudes(xe: np.ndarray, ye: np.ndarray) -> np.ndarray:
    """a_k = |y_k - b_k| / 2 (xi), b_k the line through the two nearest opposite extrema, at x_k (module doc)."""
    n = xe.size
    a = np.full(n, np.nan)
    for k in range(n if n >= 2 else 0):
        if 0 < k < n - 1:
            p, q = k - 1, k + 1
        elif k == 0:
            p, q = 1, 3
        else:
            p, q = n - 2, n - 4
        if 0 <= q < n and xe[q] != xe[p]:
            base = ye[p] + (ye[q] - ye[p]) * (xe[k] - xe[p]) / (xe[q] - xe[p])
        else:
            base = ye[p]
        a[k] = abs(ye[k] - base) / 2
    return a


def half_cycle_wavelengths(xe: np.ndarray, first: int) -> np.ndarray:
    """Wavelength (xi) of each half-cycle k -> k+1: mean of the crest-to-crest distances x_{k+2} - x_k spanning it,
    among extrema from ``first`` on (NaN before ``first``)."""
    n = xe.size
    lam = np.full(max(n - 1, 0), np.nan)
    for k in range(first, n - 1):
        spans = [xe[k + 1] - xe[k - 1]] if k - 1 >= first else []
        spans += [xe[k + 2] - xe[k]] if k + 2 < n else []
        if spans:
            lam[k] = float(np.mean(spans))
    return lam


@dataclass
class MemberOscillation:
    """The oscillation measures of one member (module doc); per-sample arrays over all its samples."""

    amplitude: np.ndarray
    wavelength: np.ndarray
    onset_threshold: float = float("nan")
    onset_d: float = float("nan")
    onset_d_err: float = float("nan")
    onset_time: float = float("nan")
    onset_time_err: float = float("nan")
    v_c: float = float("nan")
    v_c_err: float = float("nan")
    amplitude_sat: float = float("nan")
    amplitude_sat_std: float = float("nan")
    wavelength_sat: float = float("nan")
    wavelength_sat_std: float = float("nan")
    n_cycles: int = 0
    mode_amplitude: float = float("nan")
    mode_amplitude_std: float = float("nan")
    mode_wavelength: float = float("nan")
    mode_wavelength_std: float = float("nan")
    extrema: np.ndarray = field(default_factory=lambda: np.array([], dtype=np.int64))


def _std(values: np.ndarray) -> float:
    return float(np.std(values, ddof=1)) if values.size >= 2 else float("nan")


def last_cycles(xe: np.ndarray, half: np.ndarray, n_cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and crest-to-crest wavelengths (xi) of the last ``n_cycles`` full, non-overlapping cycles
    (extrema k to k+2, ending at the last extremum), from the half-cycle amplitudes ``half``."""
    starts = xe.size - 3 - 2 * np.arange(n_cycles)
    return 0.5 * (half[starts] + half[starts + 1]), xe[starts + 2] - xe[starts]


def sub_threshold_mode(xs: np.ndarray, ys: np.ndarray, s: np.ndarray, sigma: float, n_sat: int,
                       coherence: float, fit_fraction: float) -> tuple[float, float, float, float]:
    """(amplitude, its std, wavelength, its std) in xi of a regular path oscillation below the onset threshold
    (module doc, 8): the last ``n_sat`` full cycles of the extrema at the noise's prominence, NaN unless
    there are that many and their crest-to-crest distances spread by at most ``coherence`` (relative)."""
    nan = (float("nan"),) * 4
    ext = find_extrema(s, max(MODE_PROMINENCE_FLOOR, 4.0 * sigma))
    if ext.size < 2 * n_sat + 1:
        return nan
    xe, ye = refine_extrema(xs, ys, s, ext, fit_fraction)
    a = extremum_amplitudes(xe, ye)
    amp, lam = last_cycles(xe, 0.5 * (a[:-1] + a[1:]), n_sat)
    if not (np.all(lam > 0) and _std(lam) <= coherence * float(lam.mean())):
        return nan
    return float(amp.mean()), _std(amp), float(lam.mean()), _std(lam)


def member_oscillation(t: np.ndarray, x: np.ndarray, y: np.ndarray, d: np.ndarray, v: np.ndarray, end: int,
                       smooth: float = 1.0, prominence: float | None = None, min_amplitude: float = 0.2,
                       onset_fraction: float = 0.1, min_half_cycles: int = 4, n_sat: int = 3,
                       v_samples: int = 5, fit_fraction: float = 0.25,
                       mode_coherence: float = 0.15) -> MemberOscillation:
    """Oscillation measures of one member from its samples before ``end`` (module doc; lengths xi, v c_s)."""
    n = t.size
    out = MemberOscillation(np.full(n, np.nan), np.full(n, np.nan))
    idx = np.flatnonzero(np.isfinite(x) & np.isfinite(y) & np.isfinite(d) & (np.arange(n) < end))
    if idx.size < 5:
        return out
    xs, ys, ds_ = x[idx], y[idx], d[idx]
    s = smooth_along(ys, ds_, smooth)
    sigma = noise_std(ys)
    h = max(PROMINENCE_FLOOR, 4.0 * sigma) if prominence is None else prominence
    ext = find_extrema(s, h)
    out.extrema = idx[ext]
    onset = _onset_and_saturation(out, t, d, v, idx, xs, ys, s, ext, min_amplitude, onset_fraction,
                                  min_half_cycles, n_sat, v_samples, fit_fraction)
    if not onset:
        (out.mode_amplitude, out.mode_amplitude_std, out.mode_wavelength,
         out.mode_wavelength_std) = sub_threshold_mode(xs, ys, s, sigma, n_sat, mode_coherence, fit_fraction)
    return out


def _onset_and_saturation(out: MemberOscillation, t: np.ndarray, d: np.ndarray, v: np.ndarray, idx: np.ndarray,
                          xs: np.ndarray, ys: np.ndarray, s: np.ndarray, ext: np.ndarray, min_amplitude: float,
                          onset_fraction: float, min_half_cycles: int, n_sat: int, v_samples: int,
                          fit_fraction: float) -> bool:
    """Fill ``out``'s onset, per-sample and saturation measures (module doc, 4-7); False where no onset."""
    if ext.size < min_half_cycles + 1:
        return False
    xe, ye = refine_extrema(xs, ys, s, ext, fit_fraction)
    a = extremum_amplitudes(xe, ye)
    half = 0.5 * (a[:-1] + a[1:])
    a_ref = float(np.median(half[-2 * n_sat:]))
    thr = max(min_amplitude, onset_fraction * a_ref)
    out.onset_threshold = thr
    k0 = first_run(half >= thr, min_half_cycles)
    if k0 is None:
        return False
    lam = half_cycle_wavelengths(xe, k0)
    samples = idx[ext]
    for k in range(k0, ext.size - 1):
        out.amplitude[samples[k]:samples[k + 1]] = half[k]
        out.wavelength[samples[k]:samples[k + 1]] = lam[k]
    i0 = samples[k0]
    out.onset_d, out.onset_time = float(d[i0]), float(t[i0])
    i1 = samples[k0 + 1]
    out.onset_d_err, out.onset_time_err = float(d[i1] - d[i0]), float(t[i1] - t[i0])
    out.v_c = smoothed_at(v, int(i0), v_samples)
    v_half = v[i0:i1 + 1]
    out.v_c_err = _std(v_half[np.isfinite(v_half)])
    out.n_cycles = (ext.size - 1 - k0) // 2
    cyc_amp, cyc_lam = last_cycles(xe, half, min(n_sat, out.n_cycles))
    out.amplitude_sat, out.amplitude_sat_std = float(cyc_amp.mean()), _std(cyc_amp)
    out.wavelength_sat, out.wavelength_sat_std = float(cyc_lam.mean()), _std(cyc_lam)
    return True


def analysis_end(ds: xr.Dataset, split_samples: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per member: the first sample not analysed (split or divergence, else the number of samples), the split
    sample and the divergence sample (-1 where none)."""
    codes = status_codes(ds)
    status = status_array(ds)
    branches = member_series(ds, "branches")
    t = np.asarray(ds["time"].values, dtype=np.float64)
    div_t = np.asarray(ds["diverged_time"].values, dtype=np.float64) if "diverged_time" in ds \
        else np.full(ds.sizes["member"], np.nan)
    n = t.size
    end, split, div = (np.full(ds.sizes["member"], n, dtype=np.int64) for _ in range(3))
    for m in range(ds.sizes["member"]):
        sp = split_index(branches[m], status[m], codes.get("tip_split"), split_samples)
        dv = diverged_index(status[m], codes.get("diverged"), float(div_t[m]), t)
        split[m] = -1 if sp is None else sp
        div[m] = -1 if dv is None else dv
        end[m] = min(n if sp is None else sp, n if dv is None else dv)
    return end, split, div


def free_end(ds: xr.Dataset, split_samples: int = 2) -> np.ndarray:
    """Per member the first sample in which its crack no longer ran as one free tip: the split or divergence
    (:func:`analysis_end`) or the first ``reached_end`` sample, whichever comes first."""
    return np.minimum(analysis_end(ds, split_samples)[0], free_samples(ds))


def oscillations(ds: xr.Dataset, smooth: float = 1.0, prominence: float | None = None, min_amplitude: float = 0.2,
                 onset_fraction: float = 0.1, min_half_cycles: int = 4, n_sat: int = 3, v_samples: int = 5,
                 fit_fraction: float = 0.25, split_samples: int = 2, mode_coherence: float = 0.15) -> xr.Dataset:
    """Onset, amplitude and wavelength of the path oscillations of every member (module doc).

    Returns a Dataset with, per member and sample, ``amplitude`` and ``wavelength`` (xi), and per member
    ``onset_d``, ``onset_d_err`` (xi), ``onset_time``, ``onset_time_err`` (tau), ``v_c``, ``v_c_err`` (c_s),
    ``onset_threshold``, ``amplitude_sat``, ``amplitude_sat_std``, ``wavelength_sat``, ``wavelength_sat_std``
    (xi) and ``n_cycles``; for members without an onset the sub-threshold mode ``mode_amplitude``,
    ``mode_amplitude_std``, ``mode_wavelength``, ``mode_wavelength_std`` (xi; NaN where none is regular).
    """
    t = np.asarray(ds["time"].values, dtype=np.float64)
    x, y, d, v = (member_series(ds, name) for name in ("tip_x", "tip_y", "d", "v"))
    end, _, _ = analysis_end(ds, split_samples)
    members = [member_oscillation(t, x[m], y[m], d[m], v[m], int(end[m]), smooth, prominence, min_amplitude,
                                  onset_fraction, min_half_cycles, n_sat, v_samples, fit_fraction, mode_coherence)
               for m in range(ds.sizes["member"])]

    def per_member(name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in members], dtype=np.int64 if name == "n_cycles" else np.float64)

    thr = f"max({min_amplitude} xi, {onset_fraction} A_ref)"
    hc = "half-cycle: from an extremum of tip_y to the next"
    data = {
        "amplitude": (("member", "time"), np.array([r.amplitude for r in members]).reshape(x.shape), attrs(
            "xi", f"oscillation amplitude of the path's {hc}, (a_k + a_k+1)/2 with a_k = |y_k - b_k|/2, b_k the line "
                  "through the nearest opposite extrema (half peak-to-peak, drift removed); NaN before the onset")),
        "wavelength": (("member", "time"), np.array([r.wavelength for r in members]).reshape(x.shape), attrs(
            "xi", f"oscillation wavelength of the path's {hc}: mean crest-to-crest distance in tip_x "
                  "(x_k+2 - x_k) of the cycles spanning it; NaN before the onset")),
        "onset_d": ("member", per_member("onset_d"), attrs(
            "xi", f"path length d at the oscillation onset: the first extremum from which {min_half_cycles} "
                  "consecutive half-cycles have amplitudes >= onset_threshold")),
        "onset_d_err": ("member", per_member("onset_d_err"), attrs(
            "xi", "uncertainty of onset_d: path length from the onset extremum to the next (half a wavelength)")),
        "onset_time": ("member", per_member("onset_time"), attrs("tau", "time of the oscillation onset")),
        "onset_time_err": ("member", per_member("onset_time_err"), attrs(
            "tau", "uncertainty of onset_time: time from the onset extremum to the next (half a period)")),
        "onset_threshold": ("member", per_member("onset_threshold"), attrs(
            "xi", f"amplitude threshold of the onset, {thr}, A_ref the median of the last {2 * n_sat} "
                  "half-cycle amplitudes")),
        "v_c": ("member", per_member("v_c"), attrs(
            "c_s", f"crack speed at the oscillation onset (mean of v over {v_samples} samples)")),
        "v_c_err": ("member", per_member("v_c_err"), attrs(
            "c_s", "uncertainty of v_c: standard deviation of v over the onset half-cycle (the onset extremum "
                   "to the next)")),
        "amplitude_sat": ("member", per_member("amplitude_sat"), attrs(
            "xi", f"saturated oscillation amplitude: mean over the last {n_sat} full cycles")),
        "amplitude_sat_std": ("member", per_member("amplitude_sat_std"), attrs(
            "xi", "standard deviation of the amplitude over those cycles")),
        "wavelength_sat": ("member", per_member("wavelength_sat"), attrs(
            "xi", f"saturated oscillation wavelength: mean crest-to-crest distance over the last {n_sat} full cycles")),
        "wavelength_sat_std": ("member", per_member("wavelength_sat_std"), attrs(
            "xi", "standard deviation of the wavelength over those cycles")),
        "n_cycles": ("member", per_member("n_cycles"), attrs(
            "1", "full oscillation cycles from the onset to the last extremum (0: no oscillation)")),
        "mode_amplitude": ("member", per_member("mode_amplitude"), attrs(
            "xi", f"amplitude of a regular path oscillation below the onset threshold (members without an onset): "
                  f"mean over the last {n_sat} full cycles of the extrema at the noise's prominence, "
                  f"max(4 sigma, {MODE_PROMINENCE_FLOOR} xi); NaN where their crest-to-crest distances spread "
                  f"by more than {mode_coherence} (relative) or there are fewer cycles")),
        "mode_amplitude_std": ("member", per_member("mode_amplitude_std"), attrs(
            "xi", "standard deviation of mode_amplitude over those cycles")),
        "mode_wavelength": ("member", per_member("mode_wavelength"), attrs(
            "xi", f"wavelength of that sub-threshold oscillation: mean crest-to-crest distance over the last "
                  f"{n_sat} full cycles")),
        "mode_wavelength_std": ("member", per_member("mode_wavelength_std"), attrs(
            "xi", "standard deviation of mode_wavelength over those cycles")),
    }
    coords = {name: c for name, c in ds.coords.items() if c.dims in (("member",), ("time",))}
    return xr.Dataset(data, coords=coords, attrs={
        "title": "path oscillations (torchfrac.analysis.oscillations)", "smooth": smooth,
        "prominence": "auto" if prominence is None else prominence, "min_amplitude": min_amplitude,
        "onset_fraction": onset_fraction, "min_half_cycles": min_half_cycles, "n_sat": n_sat,
        "v_samples": v_samples, "fit_fraction": fit_fraction, "split_samples": split_samples,
        "mode_coherence": mode_coherence})
