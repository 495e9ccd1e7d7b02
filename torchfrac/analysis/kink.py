"""Whether a kicked crack path returns to its line: the growth rate of the tip's excursion after a kink.

After :func:`torchfrac.geometry.perturb.kink` moves a straight crack's tip sideways at crack length ``d_kick``
(xi), the path's wiggle either dies out (the straight crack is stable) or grows (unstable). A crack in a wide
strip has next to no restoring force on its line's position, so a kicked crack may settle on a new straight
line a fraction of the kick away: that ``offset`` is reported, and the growth is measured on the wiggle about
the path's local line. :func:`excursion_growth` cuts the path after the kick into windows of ``window`` xi of
crack length, takes in each the largest |tip_y - its straight-line fit| (the envelope), and fits
log(envelope) = a + r d over the windows after the first: r (1/xi) is the growth rate per unit crack length,
negative for decay; 1/|r| the e-folding length. Units: lengths xi.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

WINDOW = 26.5
"""xi of crack length per envelope window of a kink study: run 1's first studies' H/4 (H = 106 xi), about 1.5
of the paper's wavelengths (~18 xi), at every H alike: the window is the wiggle's scale, not the strip's (H/4 =
75 xi at H = 300 xi left a 600 tau study two windows, too few to fit)."""

FLAT_CHANGE = 1.2
"""An envelope whose fit changes by less than this factor over the fitted crack length is ``flat``."""

DROP = 10.0
"""A wiggle that falls by more than this factor from the kick's window to the next, and is flat after (at the
noise's level), ``decays``: faster than the windows resolve (``drop`` says by how much)."""


def excursion_growth(d: np.ndarray, tip_y: np.ndarray, d_kick: float, y_line: float, window: float,
                     floor: float = 1e-3) -> dict[str, float | int | str]:
    """The growth rate of the path's wiggle with crack length after ``d_kick`` (module doc). Returns ``rate``
    (1/xi), its standard error ``rate_err``, ``efold`` (xi, 1/|rate|), ``initial`` and ``final`` (the first and
    last fitted windows' envelope, xi), ``kick_window`` (the first window's, which holds the kick), ``offset``
    (xi: the last window's mean tip_y minus ``y_line``), ``drop`` (kick_window / initial), ``windows`` fitted and
    ``verdict`` (``decays``, ``grows``, ``flat``: |rate|
    within twice its error, or the fitted envelope changing by less than :data:`FLAT_CHANGE` over the fitted
    crack length, unless it fell by more than :data:`DROP` after the kick's window: ``decays``; or ``too short``:
    fewer than 3 windows above ``floor`` xi)."""
    d, y = np.asarray(d, dtype=np.float64), np.asarray(tip_y, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(y) & (d >= d_kick)
    d, y = d[ok], y[ok]
    out: dict[str, float | int | str] = {"rate": math.nan, "rate_err": math.nan, "efold": math.nan,
                                         "initial": math.nan, "final": math.nan, "kick_window": math.nan,
                                         "offset": math.nan, "drop": math.nan, "windows": 0, "verdict": "too short"}
    if d.size == 0:
        return out
    edges = np.arange(d_kick, d.max() + window, window)
    centres, env, means = [], [], []
    for lo, hi in itertools.pairwise(edges):
        sel = (d >= lo) & (d < hi)
        if sel.sum() >= 3:
            coef = np.polyfit(d[sel], y[sel], 1)
            centres.append(0.5 * (lo + hi))
            env.append(float(np.abs(y[sel] - np.polyval(coef, d[sel])).max()))
            means.append(float(y[sel].mean()))
    if not env:
        return out
    out["kick_window"], out["offset"] = env[0], means[-1] - y_line
    centres, env = np.array(centres[1:]), np.array(env[1:])  # the first window holds the kick itself
    if env.size:
        out["initial"], out["final"] = float(env[0]), float(env[-1])
    keep = env > floor
    if keep.sum() < 3:
        return out
    x, z = centres[keep], np.log(env[keep])
    A = np.vstack([np.ones_like(x), x]).T
    coef, *_ = np.linalg.lstsq(A, z, rcond=None)
    resid = z - A @ coef
    dof = max(1, x.size - 2)
    cov = (resid @ resid / dof) * np.linalg.inv(A.T @ A)
    rate, err = float(coef[1]), float(math.sqrt(max(cov[1, 1], 0.0)))
    span = float(x.max() - x.min())
    flat = abs(rate) <= 2 * err or abs(rate) * span < math.log(FLAT_CHANGE)
    verdict = "flat" if flat else "grows" if rate > 0 else "decays"
    drop = float(out["kick_window"]) / float(env[0])
    if verdict == "flat" and drop > DROP:  # died within the first window, then at the noise's level
        verdict = "decays"
    out.update(drop=drop, rate=rate, rate_err=err, efold=1.0 / abs(rate) if rate else math.inf, windows=int(x.size),
               verdict=verdict)
    return out


LINE_SPAN = 50.0
"""tau before the kick over which the path's line (the mean tip_y) is taken."""


def kick_response(time: np.ndarray, d: np.ndarray, tip_y: np.ndarray, t_kick: float, window: float,
                  line_span: float = LINE_SPAN) -> dict[str, float | int | str]:
    """:func:`excursion_growth` of one member's series (``time`` tau, ``d`` and ``tip_y`` xi, the samples before
    the kick included) kicked at ``t_kick`` tau: ``d_kick`` is the crack length at the last sample at or before
    it, ``y_line`` the mean tip_y over the ``line_span`` tau before it; the fit reads the samples after it.
    Returns both with the fit's keys; ``too short`` where the series has no sample before the kick."""
    t, d, y = (np.asarray(a, dtype=np.float64) for a in (time, d, tip_y))
    before = t <= t_kick + 1e-9
    if not before.any():
        return {**excursion_growth(d[:0], y[:0], math.nan, math.nan, window), "d_kick": math.nan, "y_line": math.nan}
    d_kick = float(d[before][-1])
    y_line = float(np.nanmean(y[before & (t >= t_kick - line_span)]))
    after = ~before
    return {**excursion_growth(d[after], y[after], d_kick, y_line, window), "d_kick": d_kick, "y_line": y_line}
