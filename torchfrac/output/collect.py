"""Merge the ``run.nc`` of a sweep (or of any runs on one grid) into one Dataset along ``member``.

Every run's members are kept with their parameter coordinates (``G0_over_Gamma0``, ``seed``, ...); a
config key whose value differs between the runs (``noise.amplitude=0,0.01`` in a Hydra sweep) becomes a
member coordinate too, named with ``_`` for ``.`` (``noise_amplitude``). ``run_file`` names each
member's file and ``run_member`` its index there. Runs that differ in grid or time step are refused.
A run still in progress (or one that stopped before writing run.nc) is read from its ``run.partial.nc``
(:func:`open_run`). A file written before the units convention of :mod:`torchfrac.units` (``units`` "xi",
"tau", ...) is read in it (units "1", the scale in ``units_scale``). xarray, numpy, netCDF4 and PyYAML only
(no torch, no Hydra).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
import yaml

from torchfrac.output.stream import StreamError, read_partial
from torchfrac.units import upgrade_dataset, var_attrs

__all__ = ["MergeError", "StreamError", "collect", "find_runs", "load_runs", "merge_runs", "open_run", "run_config",
           "run_file"]

MUST_MATCH: dict[str, str] = {
    "geometry": "geometry.kind", "dx": "grid.dx", "dt": "time.dt", "H": "geometry.H", "W": "geometry.W",
    "nx": "nx (grid nodes along x)", "ny": "ny (grid nodes along y)",
}
"""Global attributes every merged run must share, and the config key each stands for."""

PER_MEMBER_KEYS = ("load.G0_over_Gamma0", "material.ell0_over_xi", "material.beta", "noise.seed")
"""Config keys already kept per member (batch keys)."""

IGNORED_PREFIXES = ("output.", "resume")
"""Config keys that say where and how a run was written, not what was simulated."""

KEY_UNITS: dict[str, str] = {
    "geometry.end_margin": "xi", "geometry.sponge_width": "xi", "geometry.seed_length": "xi",
    "diagnostics.J_half_length": "xi", "diagnostics.J_half_height": "xi",
    "time.t_end": "tau", "time.arrest_time": "tau", "init.ramp_time": "tau",
}
"""Scales of the dimensional config keys (the others are fractions or ratios: "1"; :mod:`torchfrac.units`)."""


class MergeError(ValueError):
    """Runs that cannot be merged; the message names the key in which they differ."""


def run_file(directory: Path) -> Path | None:
    """A run directory's ``run.nc``, else its ``run.partial.nc`` (a run in progress or stopped), else None."""
    for name in ("run.nc", "run.partial.nc"):
        if (directory / name).is_file():
            return directory / name
    return None


def find_runs(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """The run files named by ``paths``: a ``.nc`` file itself, a run directory's ``run.nc`` (its
    ``run.partial.nc`` while it has none), or that file of every job directory of a multirun directory
    (in job order)."""
    runs: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            runs.append(p)
        elif p.is_dir() and (own := run_file(p)) is not None:
            runs.append(own)
        elif p.is_dir():
            jobs = sorted((d for d in p.iterdir() if d.is_dir() and run_file(d) is not None),
                          key=lambda d: (not d.name.isdigit(), int(d.name) if d.name.isdigit() else 0, d.name))
            if not jobs:
                raise MergeError(f"{p}: no run.nc (or run.partial.nc) in it nor in its job directories")
            runs.extend(run_file(d) for d in jobs)
        else:
            raise MergeError(f"{p}: no such file or directory")
    return runs


def open_run(path: str | os.PathLike[str], load: bool = True) -> xr.Dataset:
    """One run file: a complete file (run.nc, a merged sweep) as it is, loaded into memory (with ``load``
    False opened lazily: close it, or use it in a ``with``), or a series stream (``*.partial.nc`` of a run in
    progress or stopped) through :func:`torchfrac.output.stream.read_partial`, which derives the series
    run.nc would hold and analyses them. A file written before the units convention of :mod:`torchfrac.units`
    comes back in it (:func:`torchfrac.units.upgrade_dataset`: units "1", the old units in ``units_scale``)."""
    path = Path(path)
    if path.name.endswith(".partial.nc"):
        return read_partial(path)
    if not load:
        return upgrade_dataset(xr.open_dataset(path))
    with xr.open_dataset(path) as ds:
        loaded = ds.load()
    for var in loaded.variables.values():
        var.encoding = {}
    return upgrade_dataset(loaded)


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(tree, dict):
        return {prefix[:-1]: tree}
    out: dict[str, Any] = {}
    for k, v in tree.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


def run_config(ds: xr.Dataset) -> dict[str, Any]:
    """A run's resolved config (its ``config`` attribute) as ``{dotted.key: value}``."""
    return _flat(yaml.safe_load(ds.attrs.get("config", "")) or {})


def _check_same_grid(datasets: Sequence[xr.Dataset], sources: Sequence[str]) -> None:
    for attr, key in MUST_MATCH.items():
        first = datasets[0].attrs.get(attr)
        for ds, src in zip(datasets[1:], sources[1:], strict=True):
            other = ds.attrs.get(attr)
            same = (first == other if isinstance(first, str) or isinstance(other, str) or first is None
                    else bool(np.isclose(first, other, rtol=1e-12, atol=0.0)))
            if not same:
                raise MergeError(f"cannot merge runs that differ in {key}: {first!r} in {sources[0]}, "
                                 f"{other!r} in {src}; runs merged along member must share grid and time step")


def _swept_keys(configs: Sequence[dict[str, Any]]) -> list[str]:
    keys = sorted(set().union(*configs))
    return [k for k in keys if k not in PER_MEMBER_KEYS and not k.startswith(IGNORED_PREFIXES)
            and len({repr(c.get(k)) for c in configs}) > 1]


def _coordinate(key: str, values: list[Any]) -> xr.Variable:
    """A member coordinate of a swept config key: numbers (NaN for null), booleans or strings."""
    attrs = {"long_name": f"config key {key} (differs between the merged runs)"}
    if all(isinstance(v, bool) for v in values):
        return xr.Variable("member", np.array(values, dtype=bool), attrs)
    if all(isinstance(v, int | float) and not isinstance(v, bool) or v is None for v in values):
        data = np.array([np.nan if v is None else v for v in values])
        return xr.Variable("member", data, var_attrs(KEY_UNITS.get(key, "1"), attrs["long_name"]))
    return xr.Variable("member", np.array(["null" if v is None else str(v) for v in values], dtype=object), attrs)


def _on_times(ds: xr.Dataset, times: np.ndarray) -> xr.Dataset:
    """``ds`` on the union of sample times: NaN where a run has no sample, ``status`` carried forward."""
    if ds.sizes["time"] == times.size and np.array_equal(ds["time"].values, times):
        return ds
    status = ds["status"].reindex(time=times, method="ffill")
    out = ds.drop_vars("status").reindex(time=times)
    out["status"] = status.fillna(0).astype(np.int8).assign_attrs(ds["status"].attrs)
    return out


def _history(datasets: Sequence[xr.Dataset], sources: Sequence[str]) -> str:
    lines: list[str] = []
    for ds in datasets:
        for line in str(ds.attrs.get("history", "")).splitlines():
            if line and line not in lines:
                lines.append(line)
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines.append(f"{stamp} merged along member by torchfrac collect from {len(sources)} run(s): " + ", ".join(sources))
    return "\n".join(lines)


SNAPSHOT_DIMS = ("snapshot_time", "x", "y")
"""The dimensions of a run's field snapshots; the series (time, member) are what is left without them."""


def without_snapshots(ds: xr.Dataset) -> xr.Dataset:
    """The run's series: ``ds`` without its field snapshots (a no-op for a run that holds none)."""
    return ds.drop_dims(list(SNAPSHOT_DIMS), errors="ignore")


def merge_runs(datasets: Sequence[xr.Dataset], sources: Sequence[str]) -> xr.Dataset:
    """Concatenate runs along ``member`` (renumbered 0..N-1) with every parameter as a member coordinate;
    raise :class:`MergeError` naming the key when they do not share grid and time step. When only some runs
    hold snapshots (a run read from its partial stream holds none) the snapshots are dropped
    (``snapshots_note`` says so)."""
    if not datasets:
        raise MergeError("no runs to merge")
    _check_same_grid(datasets, sources)
    with_snaps = ["snapshot_time" in ds.dims for ds in datasets]
    drop_snaps = any(with_snaps) and not all(with_snaps)  # a run read from its partial stream holds none
    if drop_snaps:
        datasets = [without_snapshots(ds) for ds in datasets]
    configs = [run_config(ds) for ds in datasets]
    swept = _swept_keys(configs)
    times = np.unique(np.concatenate([ds["time"].values for ds in datasets]))
    parts = []
    for ds, cfg, src in zip(datasets, configs, sources, strict=True):
        n = ds.sizes["member"]
        extra = {key.replace(".", "_"): _coordinate(key, [cfg.get(key)] * n) for key in swept}
        extra["run_file"] = xr.Variable("member", np.array([src] * n, dtype=object),
                                      {"long_name": "run file the member comes from"})
        extra["run_member"] = xr.Variable("member", np.arange(n),
                                          {"units": "1", "long_name": "member index in its run file"})
        parts.append(_on_times(ds, times).assign_coords(extra))
    merged = xr.concat(parts, dim="member", data_vars="minimal", coords="minimal", compat="override",
                       join="outer", combine_attrs="drop_conflicts")
    n_total = merged.sizes["member"]
    merged = merged.assign_coords(member=xr.Variable("member", np.arange(n_total), datasets[0]["member"].attrs))
    for key in swept:  # per-key coordinates carry their own attributes (the concat keeps the first part's)
        merged[key.replace(".", "_")].attrs = parts[0][key.replace(".", "_")].attrs
    merged.attrs.update({
        "title": "torchfrac phase-field dynamic fracture runs merged along member",
        "history": _history(datasets, sources),
        "config": datasets[0].attrs.get("config", ""),
        "config_note": ("config of the first merged run; the keys in swept_keys differ between the runs and are "
                        "member coordinates (. written as _)"),
        "swept_keys": " ".join(swept),
        "merged_runs": len(datasets),
    })
    if drop_snaps:
        merged.attrs["snapshots_note"] = ("snapshots dropped: not every merged run holds them (" + ", ".join(
            src for src, has in zip(sources, with_snaps, strict=True) if not has) + " do not)")
    return merged


def load_runs(paths: Iterable[str | os.PathLike[str]], merge_single: bool = True) -> xr.Dataset:
    """The runs named by ``paths`` (files, run directories, multirun directories), loaded and merged along
    member (:func:`merge_runs`); with ``merge_single`` False a single run comes back as it is."""
    files = find_runs(paths)
    datasets = [open_run(f) for f in files]
    if len(datasets) == 1 and not merge_single:
        return datasets[0]
    return merge_runs(datasets, [str(f) for f in files])


def collect(paths: Iterable[str | os.PathLike[str]], out: str | os.PathLike[str]) -> xr.Dataset:
    """Merge the runs named by ``paths`` (files, run directories, multirun directories) and write ``out``
    (netCDF4, zlib); return the merged Dataset."""
    from torchfrac.output.netcdf import write_netcdf

    merged = load_runs(paths)
    write_netcdf(merged, out)
    return merged
