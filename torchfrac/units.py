"""How torchfrac's NetCDF files state units: CF ``units`` that UDUNITS parses, and the scale each value is in.

Every number torchfrac writes is dimensionless: a length is a multiple of xi, a time of tau, and so on. The
scales are not units UDUNITS knows (``xi``, ``tau`` and ``c_s`` fail to parse, and ``mu`` parses as a milli
atomic mass unit), so CF tools (the IOOS compliance-checker, cf-units, cf-xarray) reject or misread them.
The convention, for every variable of ``run.nc``, its partial streams, a collected sweep and the analyses:

- ``units`` is ``"1"`` (dimensionless, as UDUNITS and CF read it), for every variable;
- ``units_scale`` names the scale a value is measured in, as a symbol of :data:`SCALES` (``"xi"``,
  ``"tau"``, ``"c_s"``, ``"e_c xi^2"``, ...): the string that ``units`` held before this convention. A pure
  number (a ratio, a fraction, a count, phi) has no ``units_scale``;
- ``long_name`` ends with ``, in units of <symbol> (<what the scale is>)``.

:func:`scale_of` reads the scale of a variable in either convention (a file written before keeps the
symbol in ``units``), and :func:`upgrade_attrs` rewrites such a file's attributes in this convention
(:func:`torchfrac.output.collect.open_run` does it for every file it opens). Only the standard library.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

SCALES: dict[str, str] = {
    "xi": "dissipation-zone size",
    "tau": "dissipation time",
    "c_s": "shear wave speed",
    "mu": "shear modulus",
    "Gamma_0": "fracture energy of the crack at rest, ell_0 mu",
    "e_c xi^2": "energy per unit thickness; e_c the critical strain-energy density",
    "e_c xi": "energy per unit thickness and contour length; e_c the critical strain-energy density",
    "e_c xi^2 tau-1": "power per unit thickness; e_c the critical strain-energy density",
}
"""The scales of torchfrac's dimensionless values, by symbol (``units_scale``), with what each one is."""

SCALE_ATTR = "units_scale"
"""The attribute that names a variable's scale."""

UNITS_NOTE = (
    "All quantities are dimensionless, so every variable has units '1' (UDUNITS); the attribute units_scale "
    "names the scale a variable is measured in, and its long_name ends 'in units of' that scale: lengths in "
    "xi (dissipation-zone size), times in tau (dissipation time), velocities in c_s (shear wave speed), "
    "energies per unit thickness in e_c xi^2 (e_c: critical strain-energy density), energy densities in mu "
    "(shear modulus), energy release rates in Gamma_0 (fracture energy at rest). A variable without "
    "units_scale is a pure number (a ratio, fraction or count)."
)
"""The global ``units_note`` attribute of every file."""


def _suffix(scale: str) -> str:
    return f", in units of {scale} ({SCALES[scale]})"


def var_attrs(scale: str, long_name: str) -> dict[str, str]:
    """The ``units``, ``units_scale`` and ``long_name`` of a variable measured in ``scale`` (a symbol of
    :data:`SCALES`, or ``"1"`` for a pure number, which gets no ``units_scale``)."""
    if scale == "1":
        return {"units": "1", "long_name": long_name}
    if scale not in SCALES:
        raise ValueError(f"unknown scale {scale!r}: one of {', '.join(SCALES)} or '1'")
    return {"units": "1", "long_name": long_name + _suffix(scale), SCALE_ATTR: scale}


def scale_of(attrs: Mapping[str, Any]) -> str:
    """The scale of a variable from its attributes, in this convention or the one before it (the symbol in
    ``units``): ``"xi"``, ``"tau"``, ...; ``"1"`` for a pure number (or a variable without units)."""
    scale = attrs.get(SCALE_ATTR)
    if scale:
        return str(scale)
    return str(attrs.get("units", "1") or "1")


def base_long_name(attrs: Mapping[str, Any]) -> str:
    """A variable's ``long_name`` without the ``, in units of ...`` that :func:`var_attrs` appended."""
    long_name = str(attrs.get("long_name", ""))
    scale = attrs.get(SCALE_ATTR)
    if scale in SCALES and long_name.endswith(_suffix(str(scale))):
        return long_name[: -len(_suffix(str(scale)))]
    return long_name


def upgrade_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """A variable's attributes in this convention: a variable written before it (``units`` a symbol of
    :data:`SCALES`, no ``units_scale``) gets units ``"1"``, the symbol in ``units_scale`` and the long_name's
    suffix; any other attributes come back as they are."""
    out = dict(attrs)
    units = out.get("units")
    if SCALE_ATTR in out or not isinstance(units, str) or units not in SCALES:
        return out
    out.update(var_attrs(units, str(out.get("long_name", ""))))
    return out


def upgrade_dataset(ds: Any) -> Any:
    """``ds`` (an xarray Dataset) with the attributes of every variable in this convention
    (:func:`upgrade_attrs`), and ``units_note`` with them where the variables were upgraded; in place."""
    changed = False
    for var in ds.variables.values():
        new = upgrade_attrs(var.attrs)
        if new != var.attrs:
            var.attrs = new
            changed = True
    if changed and "units_note" in ds.attrs:
        ds.attrs["units_note"] = UNITS_NOTE
    return ds
