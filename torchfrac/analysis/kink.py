"""Whether a kicked crack path returns to its line: the growth rate of the tip's excursion after a kink.

After :func:`torchfrac.geometry.perturb.kink` moves a straight crack's tip sideways at crack length ``d_kick``
(xi), the excursion e(d) = tip_y(d) - y_line (xi) either decays (the straight crack is stable) or grows
(unstable). :func:`excursion_growth` takes the envelope of |e| (its maximum over windows of ``window`` xi of
crack length) and fits log(envelope) = a + r d over the windows after the first: r (1/xi) is the growth rate
per unit crack length, negative for decay; 1/|r| the e-folding length. Units: lengths xi.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

FLAT_CHANGE = 1.2
"""An envelope whose fit changes by less than this factor over the fitted crack length is ``flat``."""


def excursion_growth(d: np.ndarray, tip_y: np.ndarray, d_kick: float, y_line: float, window: float,
                     floor: float = 1e-3) -> dict[str, float | int | str]:
    """The growth rate of |tip_y - y_line| with crack length after ``d_kick`` (module doc). Returns ``rate``
    (1/xi), its standard error ``rate_err``, ``efold`` (xi, 1/|rate|), ``initial`` and ``final`` (the first and
    last windows' envelope, xi), ``windows`` fitted and ``verdict`` (``decays``, ``grows``, ``flat``: |rate|
    within twice its error, or the fitted envelope changing by less than :data:`FLAT_CHANGE` over the fitted
    crack length; or ``too short``: fewer than 3 windows above ``floor`` xi)."""
    d, y = np.asarray(d, dtype=np.float64), np.asarray(tip_y, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(y) & (d >= d_kick)
    d, e = d[ok], np.abs(y[ok] - y_line)
    out: dict[str, float | int | str] = {"rate": math.nan, "rate_err": math.nan, "efold": math.nan,
                                         "initial": math.nan, "final": math.nan, "windows": 0,
                                         "verdict": "too short"}
    if d.size == 0:
        return out
    edges = np.arange(d_kick, d.max() + window, window)
    centres, env = [], []
    for lo, hi in itertools.pairwise(edges):
        sel = (d >= lo) & (d < hi)
        if sel.any():
            centres.append(0.5 * (lo + hi))
            env.append(e[sel].max())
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
    out.update(rate=rate, rate_err=err, efold=1.0 / abs(rate) if rate else math.inf, windows=int(x.size),
               verdict=verdict)
    return out
