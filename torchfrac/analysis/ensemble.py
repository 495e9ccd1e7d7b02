"""Noise-seed (or any) ensembles: how often each regime occurs among members that differ only in one key.

:func:`ensemble` groups the members of a run (or of runs merged by ``torchfrac collect``) by the member
coordinates ``by`` (default: all of them except ``over``, default ``seed``, and the ones that are no parameter
of the crack, NOT_KEYS: the derived ``eps_yy`` and ``ec_over_mu``, the merge's ``run_file``, ``run_member`` and
``time_t_end``, and the merge's config keys of how a run was executed and watched, ``solver_*``,
``diagnostics_*``, ``output_*``), and returns per group and regime:

- ``count``: members in that regime, ``fraction`` = count / ``n_members``;
- ``fraction_low``, ``fraction_high``: the Wilson score interval of the fraction at ``z`` standard deviations
  (default 1, about 68 %), which stays inside [0, 1] and is not empty at a count of 0 or n, unlike the normal
  approximation, so a fraction from three seeds carries an honest uncertainty;
- ``d_mean``, ``d_std``, ``time_mean``, ``time_std``, ``v_mean``, ``v_std``: mean and sample standard deviation
  (ddof 1, NaN below two members) of ``regime_d`` (xi), ``regime_time`` (tau) and ``regime_v`` (c_s) over the
  members in that regime.

The regime per member is ds's own (``regime`` etc., as a finished run stores them) or, when absent,
:func:`torchfrac.analysis.regime` with its defaults. Runs merged with different ``t_end`` are each judged over
their own samples: a longer run has had more time to oscillate or split, so compare ensembles on one window
(``ds.sel(time=slice(None, t))`` before a fresh :func:`regime`). Only numpy and xarray.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from torchfrac.analysis._flags import attrs
from torchfrac.analysis.regime import REGIMES, regime
from torchfrac.units import base_long_name

NOT_KEYS: tuple[str, ...] = ("member", "eps_yy", "ec_over_mu", "run_file", "run_member", "time_t_end")
"""Member coordinates that are no parameter of the crack (derived from the others, or bookkeeping of a merge):
never default grouping keys."""

NOT_KEY_PREFIXES: tuple[str, ...] = ("solver_", "diagnostics_", "output_")
"""Coordinates that ``torchfrac collect`` makes of config keys that change how a run executes or is watched,
not the crack (threads, kernels, the energy watchdog, output intervals): never default grouping keys."""

_WHERE: tuple[tuple[str, str, str], ...] = (
    ("d", "regime_d", "xi"), ("time", "regime_time", "tau"), ("v", "regime_v", "c_s"))


def wilson_interval(k: np.ndarray, n: np.ndarray, z: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval (low, high) of a binomial fraction k/n at z standard deviations; NaN where n = 0."""
    k, n = np.asarray(k, dtype=np.float64), np.asarray(n, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        denom = 1.0 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)


def _plain(value: object) -> object:
    """A numpy scalar as a Python one (strings and other objects as they are)."""
    return value.item() if isinstance(value, np.generic) else value


def _stats(values: np.ndarray) -> tuple[float, float]:
    ok = values[np.isfinite(values)]
    mean = float(ok.mean()) if ok.size else float("nan")
    std = float(ok.std(ddof=1)) if ok.size >= 2 else float("nan")
    return mean, std


def ensemble(ds: xr.Dataset, over: str = "seed", by: Sequence[str] | None = None, z: float = 1.0) -> xr.Dataset:
    """Regime counts, fractions (Wilson interval at z) and where each regime was decided, per group of members
    equal in the coordinates ``by`` (module doc). Dims ``group`` and ``regime`` (the words)."""
    have = sorted(n for n, c in ds.coords.items() if c.dims == ("member",) and n != "member")
    for name in (over, *(by or ())):
        if name not in have:
            raise ValueError(f"ensemble: {name!r} is not a member coordinate of this dataset (it has {have})")
    reg = ds if "regime" in ds else regime(ds)
    keys = list(by) if by is not None else [
        n for n in have if n not in (over, *NOT_KEYS) and not n.startswith(NOT_KEY_PREFIXES)]
    values = [[_plain(ds[k].values[m]) for k in keys] for m in range(ds.sizes["member"])]
    table = [tuple(map(repr, row)) for row in values]  # repr: NaN (a null key) equals NaN
    index = {key: g for g, key in enumerate(dict.fromkeys(table))}  # first appearance: a batch's load order
    group = np.array([index[key] for key in table], dtype=np.int64)
    first = [values[table.index(key)] for key in index]
    code = np.asarray(reg["regime"].values, dtype=np.int64)
    where = {name: np.asarray(reg[var].values, dtype=np.float64) for name, var, _ in _WHERE}
    ng, nr = len(index), len(REGIMES)
    count = np.zeros((ng, nr), dtype=np.int64)
    members = np.bincount(group, minlength=ng)
    spread = {name: np.full((2, ng, nr), np.nan) for name in where}
    for g in range(ng):
        for r in range(nr):
            sel = (group == g) & (code == r)
            count[g, r] = sel.sum()
            for name, series in where.items():
                spread[name][:, g, r] = _stats(series[sel])
    low, high = wilson_interval(count, members[:, None], z)
    dims = ("group", "regime")
    data: dict[str, tuple] = {
        "n_members": ("group", members, attrs("1", f"members in the group (differing only in {over})")),
        "count": (dims, count, attrs("1", "members of the group in the regime")),
        "fraction": (dims, count / members[:, None], attrs("1", "fraction of the group's members in the regime")),
        "fraction_low": (dims, low, attrs("1", f"lower end of the Wilson score interval of fraction at z = {z}")),
        "fraction_high": (dims, high, attrs("1", f"upper end of the Wilson score interval of fraction at z = {z}")),
    }
    for name, var, scale in _WHERE:
        what = base_long_name(reg[var].attrs) or var  # the long_name without its ", in units of ..."
        data[f"{name}_mean"] = (dims, spread[name][0], attrs(scale, f"mean over the regime's members of {what}"))
        data[f"{name}_std"] = (dims, spread[name][1], attrs(
            scale, f"sample standard deviation (ddof 1) over the regime's members of {what}"))
    coords = {"group": np.arange(ng), "regime": np.array(REGIMES)}
    for i, k in enumerate(keys):
        coords[k] = ("group", np.array([row[i] for row in first]), dict(ds[k].attrs))
    return xr.Dataset(data, coords=coords, attrs={
        "title": f"regime statistics of an ensemble over {over} (torchfrac.analysis.ensemble)",
        "ensemble_over": over, "wilson_z": z})
