"""torchfrac.units: units "1" with the scale in units_scale and the long_name; read in either convention."""

import pytest

from torchfrac.units import SCALES, base_long_name, scale_of, upgrade_attrs, var_attrs


def test_a_scaled_value_has_units_one_and_names_its_scale():
    a = var_attrs("xi", "crack tip x position")
    assert a == {"units": "1", "long_name": "crack tip x position, in units of xi (dissipation-zone size)",
                 "units_scale": "xi"}
    assert scale_of(a) == "xi" and base_long_name(a) == "crack tip x position"
    pure = var_attrs("1", "load G_0 / Gamma_0")
    assert pure == {"units": "1", "long_name": "load G_0 / Gamma_0"} and scale_of(pure) == "1"
    assert base_long_name(pure) == "load G_0 / Gamma_0"
    with pytest.raises(ValueError, match="unknown scale 'cm'"):
        var_attrs("cm", "a length")


def test_attributes_written_before_the_convention_read_in_it():
    for scale in SCALES:
        old = {"units": scale, "long_name": "something", "flag": 1}
        assert scale_of(old) == scale
        new = upgrade_attrs(old)
        assert new == {**var_attrs(scale, "something"), "flag": 1} and old["units"] == scale, "a copy"
        assert upgrade_attrs(new) == new, "idempotent"
    for kept in ({"units": "1", "long_name": "a fraction"}, {"long_name": "run file"}, {}):
        assert upgrade_attrs(kept) == kept


def test_every_unit_written_parses_as_dimensionless_in_udunits():
    cf_units = pytest.importorskip("cf_units")  # with compliance-checker (the test extra)
    assert cf_units.Unit(var_attrs("xi", "x")["units"]).is_dimensionless()
    for scale in SCALES:  # why: none of the scales is a UDUNITS unit of the right kind ("mu" is a milli-dalton)
        try:
            unit = cf_units.Unit(scale)
        except ValueError:
            continue
        assert not unit.is_dimensionless(), scale
