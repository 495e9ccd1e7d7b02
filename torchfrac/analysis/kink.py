"""Whether a kicked crack path returns to its line: the growth rate of the tip's excursion after a kink.

After :func:`torchfrac.geometry.perturb.kink` moves a straight crack's tip sideways at crack length ``d_kick``
(xi), the path's wiggle either dies out (the straight crack is stable) or grows (unstable). A crack in a wide
strip has next to no restoring force on its line's position, so a kicked crack may settle on a new straight
line a fraction of the kick away: that ``offset`` is reported, and the growth is measured on the wiggle about
the path's local line. :func:`excursion_growth` cuts the path after the kick into windows of ``window`` xi of
crack length, takes in each the largest |tip_y - its straight-line fit| (the envelope), and fits
log(envelope) = a + r d over the windows after the first: r (1/xi) is the growth rate per unit crack length,
negative for decay; 1/|r| the e-folding length. A straight path is not a line to the last digit: the tip
tracker and the quenched noise leave a wiggle of their own (at H = 300 xi ~2e-5 xi early, risen tenfold by d ~
300-550 xi and ~2e-3 xi later: :func:`own_wiggle_history` of the unkicked path), and a kick that has died
out sits at that level, where the fit reads noise: :func:`kick_response` measures the same envelope over the
windows before the kick (``before``), and a path back at it ``decays`` unless the fit finds it growing
(``back_at``: the crack length after the kick at which it got there). Units: lengths xi.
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

BACK = 2.0
"""A window whose envelope is within this factor of the path's before the kick is back at the path's own level;
a path whose later half of windows is there (their median) ``decays``."""

BEFORE_WINDOWS = 4
"""Windows before the kick over which :func:`kick_response` measures the path's own wiggle (their median)."""


def envelopes(d: np.ndarray, y: np.ndarray, start: float, window: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The path's windows of ``window`` xi of crack length from ``start`` on: their centres, envelopes (the
    largest |y - the window's straight-line fit|) and mean y (xi). A window with fewer than half the samples of
    the median window (the series' last, cut short) is left out."""
    if d.size == 0:
        return np.array([]), np.array([]), np.array([])
    edges = np.arange(start, d.max() + window, window)
    rows = []
    for lo, hi in itertools.pairwise(edges):
        sel = (d >= lo) & (d < hi)
        n = int(sel.sum())
        if n >= 3:
            coef = np.polyfit(d[sel], y[sel], 1)
            rows.append((0.5 * (lo + hi), float(np.abs(y[sel] - np.polyval(coef, d[sel])).max()),
                         float(y[sel].mean()), n))
    if not rows:
        return np.array([]), np.array([]), np.array([])
    c, e, m, n = (np.array(x) for x in zip(*rows, strict=True))
    full = n >= 0.5 * np.median(n)
    return c[full], e[full], m[full]


def excursion_growth(d: np.ndarray, tip_y: np.ndarray, d_kick: float, y_line: float, window: float,
                     floor: float = 1e-3, before: float = math.nan) -> dict[str, float | int | str]:
    """The growth rate of the path's wiggle with crack length after ``d_kick`` (module doc). Returns ``rate``
    (1/xi), its standard error ``rate_err``, ``efold`` (xi, 1/|rate|), ``initial`` and ``final`` (the first and
    last fitted windows' envelope, xi), ``kick_window`` (the first window's, which holds the kick), ``offset``
    (xi: the last window's mean tip_y minus ``y_line``), ``drop`` (kick_window / initial), ``windows`` fitted,
    ``before`` (the path's own envelope before the kick, xi, as given), ``back_at`` (xi of crack length after
    ``d_kick`` to the first window within :data:`BACK` of ``before``) and ``verdict``: ``grows`` where the fit
    says so; ``decays`` where the later half of the windows is back within :data:`BACK` of ``before``; else
    from the fit, ``decays``, or ``flat`` (|rate| within twice its error, or the fitted envelope changing by less than
    :data:`FLAT_CHANGE` over the fitted crack length) unless it fell by more than :data:`DROP` after the kick's
    window (``decays``); ``too short``: fewer than 3 windows above ``floor`` xi."""
    d, y = np.asarray(d, dtype=np.float64), np.asarray(tip_y, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(y) & (d >= d_kick)
    d, y = d[ok], y[ok]
    out: dict[str, float | int | str] = {"rate": math.nan, "rate_err": math.nan, "efold": math.nan,
                                         "initial": math.nan, "final": math.nan, "kick_window": math.nan,
                                         "offset": math.nan, "drop": math.nan, "windows": 0, "before": before,
                                         "back_at": math.nan, "verdict": "too short"}
    centres, env, means = envelopes(d, y, d_kick, window)
    if not env.size:
        return out
    out["kick_window"], out["offset"] = float(env[0]), float(means[-1]) - y_line
    centres, env = centres[1:], env[1:]  # the first window holds the kick itself
    if env.size:
        out["initial"], out["final"] = float(env[0]), float(env[-1])
    back = bool(math.isfinite(before) and env.size >= 3
                and np.median(env[env.size // 2:]) <= BACK * before)
    if math.isfinite(before):
        home = np.flatnonzero(env <= BACK * before)
        if home.size:
            out["back_at"] = float(centres[home[0]] + 0.5 * window - d_kick)
    keep = env > floor
    if keep.sum() < 3:
        if back:
            out.update(windows=int(env.size), verdict="decays")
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
    if back and verdict != "grows":  # at the path's own level; a significant growth out of it still grows
        verdict = "decays"
    out.update(drop=drop, rate=rate, rate_err=err, efold=1.0 / abs(rate) if rate else math.inf, windows=int(x.size),
               verdict=verdict)
    return out


def own_wiggle(d: np.ndarray, tip_y: np.ndarray, d_kick: float, window: float) -> float:
    """The path's own wiggle before the kick (xi): the median envelope of its :data:`BEFORE_WINDOWS` windows of
    ``window`` xi before ``d_kick``, from the samples before the kick (``d``, ``tip_y``); NaN where none is."""
    d, y = np.asarray(d, dtype=np.float64), np.asarray(tip_y, dtype=np.float64)
    start = d_kick - BEFORE_WINDOWS * window
    ok = np.isfinite(d) & np.isfinite(y) & (d >= start) & (d <= d_kick)
    _, own, _ = envelopes(d[ok], y[ok], start, window)
    return float(np.median(own)) if own.size else math.nan


LINE_SPAN = 50.0
"""tau before the kick over which the path's line (the mean tip_y) is taken."""


def kick_response(time: np.ndarray, d: np.ndarray, tip_y: np.ndarray, t_kick: float, window: float,
                  line_span: float = LINE_SPAN) -> dict[str, float | int | str]:
    """:func:`excursion_growth` of one member's series (``time`` tau, ``d`` and ``tip_y`` xi, the samples before
    the kick included) kicked at ``t_kick`` tau: ``d_kick`` is the crack length at the last sample at or before
    it, ``y_line`` the mean tip_y over the ``line_span`` tau before it, and the path's own wiggle ``before`` the
    median envelope of the :data:`BEFORE_WINDOWS` windows before it; the fit reads the samples after it. Returns
    ``d_kick`` and ``y_line`` with the fit's keys; ``too short`` where the series has no sample before the kick."""
    t, d, y = (np.asarray(a, dtype=np.float64) for a in (time, d, tip_y))
    pre = t <= t_kick + 1e-9
    if not pre.any():
        return {**excursion_growth(d[:0], y[:0], math.nan, math.nan, window), "d_kick": math.nan, "y_line": math.nan}
    d_kick = float(d[pre][-1])
    y_line = float(np.nanmean(y[pre & (t >= t_kick - line_span)]))
    after = ~pre
    return {**excursion_growth(d[after], y[after], d_kick, y_line, window,
                               before=own_wiggle(d[pre], y[pre], d_kick, window)),
            "d_kick": d_kick, "y_line": y_line}


RISE = 10.0
"""The factor over its early level at which :func:`own_wiggle_history` says the path's own wiggle rose."""

EARLY_WINDOWS = 4
"""Windows, after the first (the start), over whose envelopes (their median) the path's early wiggle is taken."""


def own_wiggle_history(d: np.ndarray, tip_y: np.ndarray, window: float = WINDOW,
                       rise: float = RISE) -> dict[str, float]:
    """The unkicked path's own wiggle along its length (xi): the :func:`envelopes` of windows of ``window`` xi
    from d = 0, ``early`` the median of the :data:`EARLY_WINDOWS` after the first (which holds the start),
    ``rise_d`` the centre of the first later window whose envelope exceeds ``rise`` x early (NaN where none
    does), ``peak`` the largest envelope and ``last`` the last window's. The level a kicked path returns to, and
    how a straight crack's noise-level wiggle grows on its own before an onset or a split (or does not)."""
    d, y = np.asarray(d, dtype=np.float64), np.asarray(tip_y, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(y)
    centres, env, _ = envelopes(d[ok], y[ok], 0.0, window)
    out = {"early": math.nan, "rise_d": math.nan, "peak": math.nan, "last": math.nan}
    if env.size < EARLY_WINDOWS + 1:
        return out
    early = float(np.median(env[1:EARLY_WINDOWS + 1]))
    later = np.flatnonzero(env[EARLY_WINDOWS + 1:] > rise * early)
    out.update(early=early, peak=float(env.max()), last=float(env[-1]),
               rise_d=float(centres[EARLY_WINDOWS + 1 + later[0]]) if later.size else math.nan)
    return out
