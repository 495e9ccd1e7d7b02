"""Helpers shared by the analyses: a run's status codes, CF flag attributes, where a tip split, the valid samples.

Only numpy and xarray (and :mod:`torchfrac.units`, which needs neither).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from torchfrac.units import var_attrs

DEFAULT_STATUS: tuple[str, ...] = ("running", "arrested", "reached_end", "diverged", "tip_split")
"""Status words by code, assumed when the ``status`` variable has no ``flag_meanings``."""


def attrs(scale: str, long_name: str) -> dict[str, str]:
    """The ``units``, ``units_scale`` and ``long_name`` attributes of a variable measured in ``scale`` ("xi",
    "tau", "c_s", ..., or "1" for a pure number; :func:`torchfrac.units.var_attrs`)."""
    return var_attrs(scale, long_name)


def flag_attrs(long_name: str, meanings: tuple[str, ...]) -> dict[str, object]:
    """CF flag attributes of an int8 variable whose value i means ``meanings[i]``."""
    return {"units": "1", "long_name": long_name, "flag_values": np.arange(len(meanings), dtype=np.int8),
            "flag_meanings": " ".join(meanings)}


def status_codes(ds: xr.Dataset) -> dict[str, int]:
    """Status word -> code, from the ``flag_meanings`` / ``flag_values`` of ``status``, else DEFAULT_STATUS."""
    if "status" not in ds or "flag_meanings" not in ds["status"].attrs:
        return {name: i for i, name in enumerate(DEFAULT_STATUS)}
    meanings = str(ds["status"].attrs["flag_meanings"]).split()
    values = np.atleast_1d(ds["status"].attrs.get("flag_values", np.arange(len(meanings))))
    return {name: int(v) for name, v in zip(meanings, values, strict=False)}


def status_array(ds: xr.Dataset) -> np.ndarray:
    """The (member, time) status codes as int64; all ``running`` (0) when the dataset has none."""
    if "status" not in ds:
        return np.zeros((ds.sizes["member"], ds.sizes["time"]), dtype=np.int64)
    return np.asarray(ds["status"].transpose("member", "time").values, dtype=np.int64)


def member_series(ds: xr.Dataset, name: str) -> np.ndarray:
    """A (member, time) variable as float64, NaN when the dataset has none."""
    if name not in ds:
        return np.full((ds.sizes["member"], ds.sizes["time"]), np.nan)
    return np.asarray(ds[name].transpose("member", "time").values, dtype=np.float64)


def first_run(mask: np.ndarray, length: int) -> int | None:
    """First index that starts ``length`` consecutive True values of ``mask``, None if none does."""
    n = mask.size
    if length < 1 or n < length:
        return None
    c = np.concatenate([[0], np.cumsum(mask.astype(np.int64))])
    full = np.flatnonzero(c[length:] - c[:-length] == length)
    return int(full[0]) if full.size else None


def split_index(branches: np.ndarray, status: np.ndarray, split_code: int | None, persist: int) -> int | None:
    """First sample of one member where the tip split, None if it did not.

    The earliest of: ``status`` equal to ``split_code``, and the first of ``persist`` consecutive samples with
    ``branches`` >= 2 (NaN counts as no split).
    """
    found: list[int] = []
    if split_code is not None:
        flagged = np.flatnonzero(status == split_code)
        if flagged.size:
            found.append(int(flagged[0]))
    with np.errstate(invalid="ignore"):
        run = first_run(np.nan_to_num(branches, nan=0.0) >= 2, persist)
    if run is not None:
        found.append(run)
    return min(found) if found else None


def diverged_index(status: np.ndarray, diverged_code: int | None, diverged_time: float, time: np.ndarray) -> int | None:
    """First sample of one member flagged diverged (or at/after its ``diverged_time``), None if it did not."""
    if diverged_code is not None:
        flagged = np.flatnonzero(status == diverged_code)
        if flagged.size:
            return int(flagged[0])
    if np.isfinite(diverged_time):
        after = np.flatnonzero(time >= diverged_time)
        return int(after[0]) if after.size else time.size
    return None


def free_samples(ds: xr.Dataset) -> np.ndarray:
    """Per member the number of leading samples in which its crack ran free: up to (not including) the first
    sample flagged ``reached_end`` or ``diverged``. After reaching the end the run goes on for the other
    members, and a tip meeting the strip's end moves in jumps that are not crack growth."""
    codes = status_codes(ds)
    stop = [c for w, c in codes.items() if w in ("reached_end", "diverged")]
    status = status_array(ds)
    n = np.full(status.shape[0], status.shape[1], dtype=np.int64)
    for m in range(status.shape[0]):
        hit = np.flatnonzero(np.isin(status[m], stop))
        if hit.size:
            n[m] = int(hit[0])
    return n


def smoothed_at(values: np.ndarray, i: int, samples: int) -> float:
    """Mean of the finite ``values`` over the ``samples`` samples centred on sample i (NaN if none)."""
    lo, hi = max(0, i - samples // 2), min(values.size, i + samples // 2 + 1)
    window = values[lo:hi]
    window = window[np.isfinite(window)]
    return float(window.mean()) if window.size else float("nan")
