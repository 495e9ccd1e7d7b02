"""Fixed-width text summary of a torchfrac run, one row per member."""

from __future__ import annotations

import numpy as np
import xarray as xr

from torchfrac.analysis.oscillations import free_end
from torchfrac.output.netcdf import STATUS_MEANINGS

COLUMNS: tuple[tuple[str, int], ...] = (
    ("member", 6),
    ("G0/Gamma0", 9),
    ("ell0/xi", 8),
    ("beta", 8),
    ("seed", 6),
    ("eps_yy [%]", 10),
    ("v_final [c_s]", 13),
    ("v_max [c_s]", 11),
    ("d [xi]", 9),
    ("wander [xi]", 11),
    ("E err [%]", 9),
    ("status", 11),
    ("regime", 11),
)


def _last_finite(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite[-1]) if finite.size else float("nan")


def _max_finite(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else float("nan")


def release_samples(v: np.ndarray, window: int = 5) -> int:
    """Number of leading samples of the start's release transient: those over which v (``window``-sample running
    mean, c_s) falls. A relaxed or preloaded start's tip first moves as the phase field at the tip settles
    (1.5-2.4 c_s at the first sample), which is no crack speed; a crack starting from rest has none."""
    ok = np.isfinite(v)
    if ok.sum() < window + 1:
        return 0
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.convolve(np.where(ok, v, 0.0), np.ones(window), "valid") / np.convolve(ok, np.ones(window), "valid")
        rises = np.flatnonzero(np.diff(s) >= 0)
    return int(rises[0]) if rises.size else 0


def _status_words(ds: xr.Dataset) -> list[str]:
    meanings = ds["final_status"].attrs.get("flag_meanings")
    return str(meanings).split() if meanings else list(STATUS_MEANINGS)


def _regime_word(ds: xr.Dataset, m: int) -> str:
    """The member's regime (torchfrac.analysis.regime) as a word; '-' where the dataset has none."""
    if "regime" not in ds:
        return "-"
    words = str(ds["regime"].attrs.get("flag_meanings", "")).split()
    code = int(ds["regime"][m])
    return words[code] if 0 <= code < len(words) else f"code {code}"


def _wander(ds: xr.Dataset, m: int) -> str:
    """The member's path_wander (xi, torchfrac.analysis.regime); '-' where the dataset has none."""
    if "path_wander" not in ds or not np.isfinite(float(ds["path_wander"][m])):
        return "-"
    return f"{float(ds['path_wander'][m]):.3g}"


def _energy_error(ds: xr.Dataset, m: int) -> str:
    """The member's largest |energy_error| (the energy identity's relative error) in %; '-' where none."""
    if "energy_error" not in ds:
        return "-"
    e = np.abs(ds["energy_error"][m].values)
    e = e[np.isfinite(e)]
    return f"{100.0 * e.max():.2g}" if e.size else "-"


def summary_table(ds: xr.Dataset) -> str:
    """Return a fixed-width table: parameters, final/max speed (c_s), distance (xi), the path's largest distance
    from its starting line (xi, ``path_wander``), the energy identity's largest relative error (%,
    ``energy_error``), status, regime.

    ``v_max`` is the largest sampled speed while the crack ran as one free tip: after the start's release
    transient (:func:`release_samples`) and before a tip split (the tracker may then jump between branches), a
    divergence or reaching the end (torchfrac.analysis).
    """
    words = _status_words(ds)
    end = free_end(ds)
    header = " ".join(f"{name:>{width}}" for name, width in COLUMNS)
    lines = [header, "-" * len(header)]
    for m in range(ds.sizes["member"]):
        code = int(ds["final_status"][m])
        status = words[code] if 0 <= code < len(words) else f"code {code}"
        v = ds["v"][m].values
        cells = (
            f"{int(ds['member'][m])}",
            f"{float(ds['G0_over_Gamma0'][m]):.4g}",
            f"{float(ds['ell0_over_xi'][m]):.4g}",
            f"{float(ds['beta'][m]):.4g}",
            f"{int(ds['seed'][m])}",
            f"{100.0 * float(ds['eps_yy'][m]):.4g}",
            f"{_last_finite(v):.4f}",
            f"{_max_finite(v[release_samples(v[:end[m]]):end[m]]):.4f}",
            f"{_last_finite(ds['d'][m].values):.2f}",
            _wander(ds, m),
            _energy_error(ds, m),
            status,
            _regime_word(ds, m),
        )
        lines.append(" ".join(f"{c:>{w}}" for c, (_, w) in zip(cells, COLUMNS)))
    return "\n".join(lines)
