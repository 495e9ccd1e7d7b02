"""Crash-safe streaming of a run's records while it runs.

A :class:`RecordStream` is an append-only netCDF file in the CDF-5 format
(``NETCDF3_64BIT_DATA``) with one unlimited record dimension. Each record is
written, then the file is synced, which updates the record count in the
header last: a process killed at any moment (``kill -9`` included) leaves a
file that opens with xarray and holds every record synced before the kill.
(HDF5-based NETCDF4 files are not used here: a write interrupted mid-way can
leave an HDF5 file that no longer opens.) The complete, compressed NETCDF4
file is written separately at the end of the run.

Layout of the two streams of a run ``run.nc``:

- ``run.partial.nc``: dims (time, member); every time series sampled at the
  output interval, the member coordinates, ``status`` (int8 flags) and, per
  sample, the members' divergence and tip-splitting record as known then
  (``diverged_time``, ``split_time``, ``split_d``, ``split_y``,
  ``split_side``); the run's global attributes (grid, dt, config).
- ``run.snapshots.partial.nc``: dims (snapshot_time, member, y, x); the
  float32 snapshot fields and each member's treadmill window offset.

Series derived from the sampled ones (speeds, G, the energy error) are
computed when the final file is written; the streams hold what they are
computed from. :func:`read_partial` computes them from a series stream in the
same way (:func:`torchfrac.derived.derive_series`) and analyses the result, so
a run in progress, or one that crashed, reads like a finished one.
"""

from __future__ import annotations

import os
from datetime import UTC, datetime
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr
import yaml

from torchfrac.derived import derive_series, split_record
from torchfrac.output.netcdf import (
    DIVERGED_ATTRS,
    MEMBER_ATTRS,
    SNAPSHOT_ATTRS,
    SPLIT_ATTRS,
    STATUS_MEANINGS,
    RunRecord,
    build_dataset,
    global_attrs,
)
from torchfrac.units import UNITS_NOTE, var_attrs

MEMBER_STATE: dict[str, tuple[str, str, str]] = {
    "diverged_time": ("f8", DIVERGED_ATTRS[0], DIVERGED_ATTRS[1] + " (NaN: not yet), as known at the sample"),
    **{k: ("i1" if k == "split_side" else "f8", SPLIT_ATTRS[k][0], SPLIT_ATTRS[k][1] + ", as known at the sample")
       for k in ("split_time", "split_d", "split_y", "split_side")},
}
"""The members' divergence and split record, streamed with every sample: {name: (dtype, scale, long_name)}."""


class StreamError(ValueError):
    """A file :func:`read_partial` cannot read: not a series stream of this version, or one without a sample."""


SERIES_STREAM_STATUS = "in progress: partial stream (the complete file is written at the end of the run)"
"""The ``run_status`` attribute of a series stream (how :func:`read_partial` knows one)."""


def partial_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The series and snapshot stream files that go with the final file ``path``."""
    p = Path(path)
    return p.with_name(p.stem + ".partial.nc"), p.with_name(p.stem + ".snapshots.partial.nc")


class RecordStream:
    """Append-only CDF-5 file with an unlimited record dimension; each :meth:`append` is synced to disk.

    ``fixed``: ``{name: (dims, values, scale, long_name)}`` written once;
    ``records``: ``{name: (dims after the record dim, numpy dtype, scale, long_name)}``; ``record_attrs`` is the
    record coordinate's ``(scale, long_name)``. A scale is a symbol of :data:`torchfrac.units.SCALES` or ``"1"``
    (:func:`torchfrac.units.var_attrs` writes ``units``, ``units_scale`` and ``long_name``).
    """

    def __init__(self, path: str | os.PathLike[str], record_dim: str, record_attrs: tuple[str, str],
                 dims: dict[str, int], fixed: dict[str, tuple], records: dict[str, tuple],
                 attrs: dict[str, object]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.record_dim = record_dim
        self.n = 0
        nc = netCDF4.Dataset(self.path, "w", format="NETCDF3_64BIT_DATA")
        nc.createDimension(record_dim, None)
        for name, size in dims.items():
            nc.createDimension(name, size)
        v = nc.createVariable(record_dim, "f8", (record_dim,))
        v.setncatts(var_attrs(*record_attrs))
        for name, (vdims, values, scale, long_name) in fixed.items():
            values = np.asarray(values)
            var = nc.createVariable(name, values.dtype, vdims)
            var.setncatts(var_attrs(scale, long_name))
            var[:] = values
        for name, (vdims, dtype, scale, long_name) in records.items():
            var = nc.createVariable(name, dtype, (record_dim, *vdims))
            var.setncatts(var_attrs(scale, long_name))
            if name == "status":
                var.flag_values = np.arange(len(STATUS_MEANINGS), dtype=np.int8)
                var.flag_meanings = " ".join(STATUS_MEANINGS)
        nc.setncatts({k: v for k, v in attrs.items() if v is not None})
        nc.sync()
        self.nc = nc

    def append(self, coord: float, values: dict[str, np.ndarray]) -> None:
        """Write one record (the record coordinate last), then sync."""
        i = self.n
        for name, val in values.items():
            self.nc.variables[name][i] = val
        self.nc.variables[self.record_dim][i] = coord
        self.nc.sync()
        self.n += 1

    def close(self) -> None:
        if self.nc is not None and self.nc.isopen():
            self.nc.close()
        self.nc = None


def series_stream(path: Path, members: dict[str, np.ndarray], config_yaml: str,
                  series_attrs: dict[str, tuple[str, str]], names: tuple[str, ...],
                  run_attrs: dict[str, object] | None = None) -> RecordStream:
    """The stream of the sampled time series ``names`` (``*.partial.nc``) of a batch, with the members' state
    (:data:`MEMBER_STATE`) per sample and the run's global attributes ``run_attrs``."""
    n = len(next(iter(members.values())))
    fixed = {name: (("member",), np.asarray(members[name], dtype=np.int64 if name == "seed" else np.float64), *ua)
             for name, ua in MEMBER_ATTRS.items()}
    records = {name: (("member",), "f8", *series_attrs[name]) for name in names}
    records["status"] = (("member",), "i1", "1", "member run status")
    records.update({name: (("member",), *dul) for name, dul in MEMBER_STATE.items()})
    attrs = global_attrs(config_yaml, {**(run_attrs or {}), "run_status": SERIES_STREAM_STATUS})
    return RecordStream(path, "time", ("tau", "simulated time"), {"member": n}, fixed, records, attrs)


def snapshot_stream(path: Path, n_member: int, x: np.ndarray, y: np.ndarray, config_yaml: str) -> RecordStream:
    """The stream of snapshot fields (``*.snapshots.partial.nc``)."""
    fixed = {"x": (("x",), np.asarray(x, np.float64), "xi", "node x coordinate (material frame)"),
             "y": (("y",), np.asarray(y, np.float64), "xi", "node y coordinate (material frame)")}
    records = {name: (("member", "y", "x"), "f4", *ua) for name, ua in SNAPSHOT_ATTRS.items()}
    records["window_offset"] = (("member",), "f8", "xi", "treadmill window offset of the snapshot")
    attrs = global_attrs(config_yaml, {"run_status": "in progress: partial stream of snapshots"})
    return RecordStream(path, "snapshot_time", ("tau", "simulated time of snapshot"),
                        {"member": n_member, "y": len(y), "x": len(x)}, fixed, records, attrs)


def read_snapshots(path: str | os.PathLike[str], upto: float) -> list[tuple[float, dict[str, np.ndarray]]]:
    """Snapshots at times <= ``upto`` (tau) from a snapshot stream or a complete run file."""
    out: list[tuple[float, dict[str, np.ndarray]]] = []
    with netCDF4.Dataset(path) as nc:
        if "snapshot_time" not in nc.variables:
            return out
        times = np.asarray(nc.variables["snapshot_time"][:], dtype=np.float64)
        for i, t in enumerate(times):
            if t <= upto + 1e-9:
                fields = {}
                for name in SNAPSHOT_ATTRS:
                    var = nc.variables[name]
                    var.set_auto_mask(False)
                    fields[name] = np.asarray(var[i], dtype=np.float32)
                for name in ("window_offset", "snapshot_window_offset"):  # stream, final file
                    var = nc.variables.get(name)
                    if var is not None and var.dimensions[0] == "snapshot_time":
                        fields["window_offset"] = np.asarray(var[i], dtype=np.float64)
                if "window_offset" not in fields:
                    fields["window_offset"] = np.zeros(fields["phi"].shape[0])
                out.append((float(t), fields))
    return out


class RunStreams:
    """The two streams of a run (series and snapshots), opened together and removed once the final file exists."""

    def __init__(self, final_path: str | os.PathLike[str], members: dict[str, np.ndarray], x: np.ndarray,
                 y: np.ndarray, config_yaml: str, series_attrs: dict[str, tuple[str, str]], names: tuple[str, ...],
                 run_attrs: dict[str, object] | None = None):
        self.series_path, self.snap_path = partial_paths(final_path)
        n = len(next(iter(members.values())))
        self.names = tuple(names)
        self.series = series_stream(self.series_path, members, config_yaml, series_attrs, self.names, run_attrs)
        self.snaps = snapshot_stream(self.snap_path, n, x, y, config_yaml)

    def sample(self, t: float, values: dict[str, np.ndarray], status: np.ndarray,
               state: dict[str, np.ndarray]) -> None:
        """One sample: ``values`` of the streamed series, ``status`` and the members' ``state``
        (:data:`MEMBER_STATE`), each [B]."""
        self.series.append(t, {**{k: values[k] for k in self.names}, "status": status.astype(np.int8),
                               **{k: np.asarray(state[k]).astype(MEMBER_STATE[k][0]) for k in MEMBER_STATE}})

    def snapshot(self, t: float, fields: dict[str, np.ndarray]) -> None:
        self.snaps.append(t, fields)

    def close(self) -> None:
        self.series.close()
        self.snaps.close()

    def remove(self) -> None:
        """Close and delete both streams (after the complete file has been written)."""
        self.close()
        self.series_path.unlink(missing_ok=True)
        self.snap_path.unlink(missing_ok=True)


def read_partial(path: str | os.PathLike[str]) -> xr.Dataset:
    """The Dataset of a run from its series stream ``run.partial.nc`` (a run in progress, or one that stopped
    before it wrote run.nc), shaped as run.nc is: the sampled series, the series derived from them
    (:func:`torchfrac.derived.derive_series`), ``status`` and ``final_status`` (at the last sample), the
    members' divergence and split record as of the last sample, the run's global attributes, and the
    oscillation and regime analysis (:func:`torchfrac.analysis.analyse_run`). No snapshots. ``run_status``
    says that it is partial and to which time. Raises :class:`StreamError` for a file that is not a series
    stream of this version, or that holds no sample yet."""
    from torchfrac.analysis import analyse_run

    path = Path(path)
    with xr.open_dataset(path) as opened:
        ds = opened.load()
    missing = [k for k in ("status", *MEMBER_STATE) if k not in ds]
    if ds.attrs.get("run_status") != SERIES_STREAM_STATUS or missing:
        why = f"lacks {', '.join(missing)}" if missing else f"run_status is {ds.attrs.get('run_status')!r}"
        raise StreamError(f"{path}: not a series stream of this torchfrac ({why}); only run.partial.nc files "
                         "written by this version can be read (run.snapshots.partial.nc holds no series)")
    n_time = ds.sizes["time"]
    if n_time == 0:
        raise StreamError(f"{path}: the run has recorded no sample yet")
    time = np.asarray(ds["time"].values, dtype=np.float64)
    members = {name: np.asarray(ds[name].values) for name in MEMBER_ATTRS}
    sampled = {str(k): np.asarray(v.values, dtype=np.float64).T for k, v in ds.data_vars.items()
               if v.dims == ("time", "member") and k not in ("status", *MEMBER_STATE)}
    series = derive_series(time, sampled, members["beta"])
    last = {k: np.asarray(ds[k].values[-1]) for k in MEMBER_STATE}
    split = split_record(time, series["v"], last)
    record = RunRecord(time=time, members=members, series=series,
                       status=np.asarray(ds["status"].values, dtype=np.int8).T,
                       diverged_time=last["diverged_time"], split=split, config_yaml=str(ds.attrs.get("config", "")))
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {**ds.attrs, "units_note": UNITS_NOTE,  # the variables are rebuilt in this version's convention
             "run_status": f"partial: {n_time} samples to t = {time[-1]:g} tau, read from the stream {path.name} "
                           "(the run was in progress, or stopped before it wrote its complete file)",
             "history": f"{ds.attrs.get('history', '')}\n{stamp} derived series and analysis added by "
                        "torchfrac.output.stream.read_partial".strip()}
    cfg = yaml.safe_load(record.config_yaml) if record.config_yaml else None
    split_samples = int(((cfg or {}).get("diagnostics") or {}).get("split_samples", 2))
    return analyse_run(build_dataset(record, attrs), split_samples=split_samples)
