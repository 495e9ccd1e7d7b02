"""CF-1.10 netCDF output of a batched torchfrac run.

All quantities are in the model's dimensionless units: lengths in xi (dissipation-zone
size), time in tau (dissipation time), velocities in c_s (shear wave speed), energies
per unit thickness in e_c xi^2, energy densities in mu. Each variable has units "1"
(UDUNITS) and names its scale in ``units_scale`` and its long_name (:mod:`torchfrac.units`);
the tables below give (scale, long_name) per variable.
"""

from __future__ import annotations

import importlib.metadata
import os
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import xarray as xr

from torchfrac.units import UNITS_NOTE, var_attrs

STATUS_MEANINGS: tuple[str, ...] = ("running", "arrested", "reached_end", "diverged", "tip_split")
"""Status words, indexed by status code (int8)."""

REFERENCES = (
    "C.-H. Chen, E. Bouchbinder, A. Karma, Nature Physics 13, 1186 (2017), "
    "doi:10.1038/nphys4237"
)

# The tables below map a variable to (scale, long_name): the scale a symbol of torchfrac.units.SCALES ("xi",
# "tau", ...) or "1" for a pure number; torchfrac.units.var_attrs turns it into units "1", units_scale, long_name.
MEMBER_ATTRS: dict[str, tuple[str, str]] = {
    "G0_over_Gamma0": ("1", "load G_0 / Gamma_0"),
    "ell0_over_xi": ("1", "ell_0 / xi with ell_0 = Gamma_0 / mu"),
    "ec_over_mu": ("1", "e_c / mu"),
    "beta": ("1", "beta = tau c_s / xi"),
    "seed": ("1", "noise seed"),
    "eps_yy": ("1", "background strain eps_yy of the stretched intact strip (fraction)"),
}

SERIES_ATTRS: dict[str, tuple[str, str]] = {
    "tip_x": ("xi", "crack tip x position (phi = 1/2 contour)"),
    "tip_y": ("xi", "crack tip y position (phi = 1/2 contour)"),
    "vx": ("c_s", "crack tip velocity x component"),
    "vy": ("c_s", "crack tip velocity y component"),
    "v": ("c_s", "crack tip speed"),
    "d": ("xi", "crack propagation distance along the path"),
    "kinetic_energy": ("e_c xi^2", "kinetic energy"),
    "elastic_energy": ("e_c xi^2", "elastic strain energy"),
    "surface_energy": ("e_c xi^2", "phase-field surface energy"),
    "potential_energy": ("e_c xi^2", "potential energy (elastic + surface)"),
    "dissipated_energy": ("e_c xi^2", "cumulative dissipated energy int 2D dt"),
    "total_energy": ("e_c xi^2", "kinetic + potential + dissipated energy"),
    "window_offset": ("xi", "treadmill window offset: x_material = x_window + window_offset (0 in a fixed strip)"),
    "treadmill_energy": ("e_c xi^2", ("cumulative energy exchanged through a treadmill's open ends (entering "
                                      "stretched material, minus the dropped wake and the waves absorbed in the end "
                                      "layers); total_energy - ramp_work - treadmill_energy is conserved")),
    "ramp_work": ("e_c xi^2", ("cumulative work of the load ramp (init.ramp_time: energy added by the uniform "
                               "stretch increments); total_energy - ramp_work - treadmill_energy is conserved")),
    "energy_error": ("1", ("relative error of the energy identity (E - E(t=0)) / |E(t=0)|, E = total_energy - "
                           "ramp_work - treadmill_energy; above diagnostics.energy_diverged a member is diverged")),
    "applied_eps_yy": ("1", "background strain eps_yy applied at the time (the load ramp raises it to eps_yy)"),
    "G": ("Gamma_0", "energy release rate G = J/|V|, J-integral on a rectangle around the tip moving with it"),
    "G_steady": ("Gamma_0", ("energy release rate from the steady-state J-integral "
                             "oint [(U+T) e.n - s_ij n_j (e.grad) u_i] dC, e = V/|V| (Rice's J at rest)")),
    "J_Ax": ("e_c xi", "J-integral part oint (U + T) n_x dC on the tip contour"),
    "J_Ay": ("e_c xi", "J-integral part oint (U + T) n_y dC on the tip contour"),
    "J_B": ("e_c xi^2 tau-1", "J-integral part oint s_ij (du_i/dt) n_j dC on the tip contour"),
    "J_Cx": ("e_c xi", "J-integral part -oint s_ij n_j (du_i/dx) dC on the tip contour"),
    "J_Cy": ("e_c xi", "J-integral part -oint s_ij n_j (du_i/dy) dC on the tip contour"),
    "branches": ("1", ("number of crack branches: the most separate phi < 1/2 runs along y in a node column between "
                       "diagnostics.branch_near and branch_far behind the most advanced point (2 or more: tip-split)")),
    "left_tip_x": ("xi", "left crack tip x position of a centred crack (phi = 1/2 contour)"),
    "left_tip_y": ("xi", "left crack tip y position of a centred crack (phi = 1/2 contour)"),
    "left_v": ("c_s", "left crack tip speed of a centred crack"),
    "crack_length": ("xi", "crack length a of a centred crack, tip to tip"),
}

OPTIONAL_SERIES: tuple[str, ...] = ("left_tip_x", "left_tip_y", "left_v", "crack_length")
"""Series only some geometries have (the centred crack's second tip)."""

SPLIT_ATTRS: dict[str, tuple[str, str]] = {
    "split_time": ("tau", ("time of tip-splitting: first of the consecutive samples with two or more branches "
                          "(NaN: no split)")),
    "split_d": ("xi", "crack propagation distance d at tip-splitting"),
    "split_v": ("c_s", "crack tip speed at tip-splitting: mean over the 5 samples ending at split_time"),
    "split_y": ("xi", "y of the fork: centroid of the broken nodes in the branched column nearest the tip"),
    "split_side": ("1", "branch the tracked tip follows after tip-splitting: +1 above split_y, -1 below, 0 no split"),
}
"""Per-member tip-splitting variables of a run (:class:`torchfrac.recording.Recorder`)."""

DIVERGED_ATTRS: tuple[str, str] = ("tau", "time at which the member diverged")

SNAPSHOT_ATTRS: dict[str, tuple[str, str]] = {
    "phi": ("1", "phase field phi (1 intact, 0 broken)"),
    "strain_energy": ("mu", "strain-energy density e_strain (undegraded, node average of cells)"),
    "ux": ("xi", "displacement x component"),
    "uy": ("xi", "displacement y component"),
}

SNAPSHOT_DIMS = ("snapshot_time", "member", "y", "x")


@dataclass
class RunRecord:
    """Numpy-only record of a batched run (B members, T recorded times).

    snapshots, when given, holds "time" [S] (tau), "x" [nx] and "y" [ny] (xi node
    coordinates) and float32 fields "phi", "strain_energy", "ux", "uy" of shape
    [S, B, ny, nx].
    """

    time: np.ndarray
    members: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    status: np.ndarray
    diverged_time: np.ndarray
    split: dict[str, np.ndarray] = field(default_factory=dict)
    snapshots: dict[str, np.ndarray] | None = None
    config_yaml: str = ""
    attrs: dict[str, str | int | float] = field(default_factory=dict)


def _status_attrs(long_name: str) -> dict[str, object]:
    return {
        "units": "1",
        "long_name": long_name,
        "flag_values": np.arange(len(STATUS_MEANINGS), dtype=np.int8),
        "flag_meanings": " ".join(STATUS_MEANINGS),
    }


def _check_keys(
    what: str, got: dict[str, np.ndarray], expected: dict[str, object], optional: tuple[str, ...] = ()
) -> None:
    missing = sorted(set(expected) - set(got) - set(optional))
    extra = sorted(set(got) - set(expected))
    if missing or extra:
        raise ValueError(f"{what}: missing keys {missing}, unexpected keys {extra}")


def _check_shape(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> None:
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")


def _versions() -> tuple[str, str]:
    try:
        version = importlib.metadata.version("torchfrac")
    except importlib.metadata.PackageNotFoundError:
        version = "0+unknown"
    import torch

    return version, torch.__version__


def global_attrs(config_yaml: str, extra: dict[str, object] | None = None) -> dict[str, object]:
    """CF global attributes (Conventions, title, source with versions, history, ...) plus ``extra``."""
    version, torch_version = _versions()
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs: dict[str, object] = {
        "Conventions": "CF-1.10",
        "title": "torchfrac phase-field dynamic fracture run",
        "source": f"torchfrac {version} (torch {torch_version})",
        "history": f"{stamp} created by torchfrac",
        "references": REFERENCES,
        "units_note": UNITS_NOTE,
        "config": config_yaml,
    }
    for key, value in (extra or {}).items():
        attrs[key] = int(value) if isinstance(value, bool) else value
    return attrs


def build_dataset(record: RunRecord, attrs: dict[str, object] | None = None) -> xr.Dataset:
    """Build the CF-annotated xarray Dataset of a run (dims member, time[, snapshot_time, y, x]).

    Its global attributes are ``attrs`` as given, else :func:`global_attrs` of the record's config and attrs."""
    time = np.asarray(record.time, dtype=np.float64)
    status = np.asarray(record.status, dtype=np.int8)
    if time.ndim != 1 or status.ndim != 2:
        raise ValueError("time must be [T] and status [B, T]")
    n_member, n_time = status.shape
    _check_shape("time", time, (n_time,))
    _check_keys("members", record.members, MEMBER_ATTRS)
    _check_keys("series", record.series, SERIES_ATTRS, OPTIONAL_SERIES)

    coords: dict[str, xr.Variable] = {
        "member": xr.Variable(
            "member", np.arange(n_member), var_attrs("1", "ensemble member index")
        ),
        "time": xr.Variable("time", time, var_attrs("tau", "simulated time")),
    }
    for name, (scale, long_name) in MEMBER_ATTRS.items():
        dtype = np.int64 if name == "seed" else np.float64
        values = np.asarray(record.members[name], dtype=dtype)
        _check_shape(f"members[{name!r}]", values, (n_member,))
        coords[name] = xr.Variable("member", values, var_attrs(scale, long_name))

    data_vars: dict[str, xr.Variable] = {}
    for name, (scale, long_name) in SERIES_ATTRS.items():
        if name not in record.series:
            continue
        values = np.asarray(record.series[name], dtype=np.float64)
        _check_shape(f"series[{name!r}]", values, (n_member, n_time))
        data_vars[name] = xr.Variable(
            ("member", "time"), values, var_attrs(scale, long_name)
        )

    data_vars["status"] = xr.Variable(
        ("member", "time"), status, _status_attrs("member run status")
    )
    final_status = status[:, -1] if n_time else np.zeros(n_member, dtype=np.int8)
    data_vars["final_status"] = xr.Variable(
        "member",
        final_status,
        _status_attrs("member run status at the last recorded time"),
    )
    diverged_time = np.asarray(record.diverged_time, dtype=np.float64)
    _check_shape("diverged_time", diverged_time, (n_member,))
    data_vars["diverged_time"] = xr.Variable("member", diverged_time, var_attrs(*DIVERGED_ATTRS))
    for name, (scale, long_name) in SPLIT_ATTRS.items():
        if name not in record.split:
            continue
        values = np.asarray(record.split[name], dtype=np.int8 if name == "split_side" else np.float64)
        _check_shape(f"split[{name!r}]", values, (n_member,))
        data_vars[name] = xr.Variable("member", values, var_attrs(scale, long_name))

    if record.snapshots is not None:
        snaps = record.snapshots
        _check_keys("snapshots", snaps, {"time": 0, "x": 0, "y": 0, "window_offset": 0, **SNAPSHOT_ATTRS},
                    ("window_offset",))
        s_time = np.asarray(snaps["time"], dtype=np.float64)
        x = np.asarray(snaps["x"], dtype=np.float64)
        y = np.asarray(snaps["y"], dtype=np.float64)
        coords["snapshot_time"] = xr.Variable(
            "snapshot_time", s_time, var_attrs("tau", "simulated time of snapshot")
        )
        coords["x"] = xr.Variable(
            "x", x, var_attrs("xi", "node x coordinate (window frame; the material frame in a fixed strip)")
        )
        coords["y"] = xr.Variable(
            "y", y, var_attrs("xi", "node y coordinate (material frame)")
        )
        offset = np.asarray(snaps.get("window_offset", np.zeros((s_time.size, n_member))), dtype=np.float64)
        _check_shape("snapshots['window_offset']", offset, (s_time.size, n_member))
        coords["snapshot_window_offset"] = xr.Variable(
            ("snapshot_time", "member"), offset,
            var_attrs("xi", "treadmill window offset of the snapshot (0 in a fixed strip)"))
        coords["x_material"] = xr.Variable(
            ("snapshot_time", "member", "x"), x[None, None, :] + offset[:, :, None],
            var_attrs("xi", "node x coordinate in the material frame, x + snapshot_window_offset"))
        shape = (s_time.size, n_member, y.size, x.size)
        for name, (scale, long_name) in SNAPSHOT_ATTRS.items():
            values = np.asarray(snaps[name], dtype=np.float32)
            _check_shape(f"snapshots[{name!r}]", values, shape)
            data_vars[name] = xr.Variable(
                SNAPSHOT_DIMS, values, var_attrs(scale, long_name)
            )

    if attrs is None:
        attrs = global_attrs(record.config_yaml, record.attrs)
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def _encoding(ds: xr.Dataset) -> dict[str, dict[str, object]]:
    encoding: dict[str, dict[str, object]] = {}
    for name, var in ds.variables.items():
        enc: dict[str, object] = {"zlib": True, "complevel": 4}
        if name in ds.coords or not np.issubdtype(var.dtype, np.floating):
            enc["_FillValue"] = None
        if var.dims == SNAPSHOT_DIMS:
            enc["chunksizes"] = (1, 1, ds.sizes["y"], ds.sizes["x"])
        encoding[str(name)] = enc
    return encoding


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write ds atomically to path (netCDF4, zlib level 4); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        ds.to_netcdf(
            tmp_path, engine="netcdf4", format="NETCDF4", encoding=_encoding(ds)
        )
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path
