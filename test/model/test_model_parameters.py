"""DeviceParameters: Table 1 defaults in SI, overrides by name, refusals that name the value."""

from __future__ import annotations

import dataclasses
import math

import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import (
    PARAMETER_UNITS,
    CberbError,
    DeviceParameters,
    ParameterError,
    parse_overrides,
)

TABLE1 = {
    "beam_length": 400e-6,
    "beam_width": 10e-6,
    "beam_thickness": 10e-6,
    "body_length": 100e-6,
    "body_width": 200e-6,
    "body_thickness": 10e-6,
    "electrode_width": 10e-6,
    "gap": 2e-6,
    "eccentricity": 50e-6,
    "youngs_modulus": 160e9,
    "density": 2330.0,
    "permittivity": 8.854e-12,
}


def test_table1_defaults() -> None:
    d = DeviceParameters()
    assert d.as_dict() == TABLE1
    assert set(PARAMETER_UNITS) == set(TABLE1)
    assert PARAMETER_UNITS["youngs_modulus"] == "Pa"


def test_derived_quantities() -> None:
    """Mass, inertias and section moments from the notes' formulas, recomputed here."""
    d = DeviceParameters()
    m = 2330.0 * 100e-6 * 200e-6 * 10e-6
    assert_allclose(d.body_mass, m, rtol=1e-15)
    assert_allclose(
        d.body_inertias,
        (m * (4e-8 + 1e-10) / 12, m * (1e-8 + 1e-10) / 12, m * (1e-8 + 4e-8) / 12),
        rtol=1e-14,
    )
    assert_allclose(d.beam_mass_per_length, 2330.0 * 1e-10, rtol=1e-15)
    wide = DeviceParameters(beam_width=8e-6, beam_thickness=12e-6)
    assert_allclose(wide.area_moment_sense, 12e-6 * 8e-6**3 / 12, rtol=1e-15)  # b a^3 / 12
    assert_allclose(wide.area_moment_drive, 8e-6 * 12e-6**3 / 12, rtol=1e-15)  # a b^3 / 12
    assert_allclose(d.electrode_area, 10e-6 * 100e-6, rtol=1e-15)


def test_overrides_by_name() -> None:
    d = DeviceParameters().with_overrides({"youngs_modulus": 169e9, "gap": 3e-6})
    assert d.youngs_modulus == 169e9 and d.gap == 3e-6
    assert d.beam_length == 400e-6
    assert DeviceParameters(youngs_modulus=169e9) == d.with_overrides({"gap": 2e-6})
    # Integers are accepted and stored as floats.
    assert isinstance(DeviceParameters(density=2330).density, float)


def test_frozen() -> None:
    d = DeviceParameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.gap = 1e-6  # type: ignore[misc]
    hash(d)  # frozen dataclasses are hashable (the mode cache relies on value semantics)


def test_unknown_name() -> None:
    with pytest.raises(ParameterError) as info:
        DeviceParameters().with_overrides({"youngs_modulos": 1.0})
    msg = str(info.value)
    assert "youngs_modulos" in msg and "allowed" in msg and "youngs_modulus" in msg


@pytest.mark.parametrize(
    ("value", "shown", "allowed"),
    [
        (math.nan, "nan", "finite"),
        (math.inf, "inf", "finite"),
        (-math.inf, "-inf", "finite"),
        (-1e-6, "-1e-06", "> 0"),
        (0.0, "0", "> 0"),
        ("thin", "'thin'", "positive"),
        (True, "True", "positive"),
        (None, "None", "positive"),
    ],
)
@pytest.mark.parametrize("name", ["beam_length", "gap", "youngs_modulus", "eccentricity"])
def test_bad_values_raise_parameter_error(
    name: str, value: object, shown: str, allowed: str
) -> None:
    with pytest.raises(ParameterError) as info:
        DeviceParameters(**{name: value})  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError) and isinstance(info.value, CberbError)
    msg = str(info.value)
    assert name in msg and shown in msg and "allowed" in msg and allowed in msg
    assert PARAMETER_UNITS[name] in msg
    with pytest.raises(ParameterError):
        DeviceParameters().with_overrides({name: value})  # type: ignore[dict-item]


def test_eccentricity_beyond_body_length() -> None:
    with pytest.raises(ParameterError) as info:
        DeviceParameters(eccentricity=101e-6)
    msg = str(info.value)
    assert "0.000101" in msg and "body_length" in msg and "eccentricity <= body_length" in msg
    DeviceParameters(eccentricity=100e-6)  # equal is allowed (centre of mass at the far end)


def test_gap_not_small() -> None:
    with pytest.raises(ParameterError, match="gap"):
        DeviceParameters(gap=400e-6)


def test_parse_overrides() -> None:
    assert parse_overrides(["youngs_modulus=169e9"]) == {"youngs_modulus": 169e9}
    assert parse_overrides([" gap = 3e-6"]) == {"gap": 3e-6}
    assert parse_overrides(None) == {}
    d = DeviceParameters().with_overrides(parse_overrides(["youngs_modulus=169e9"]))
    assert d.youngs_modulus == 169e9


@pytest.mark.parametrize(
    ("item", "shown"),
    [
        ("youngs_modulus", "youngs_modulus"),
        ("=1", "=1"),
        ("modulus=1", "modulus"),
        ("gap=two", "two"),
        ("gap=nan", "nan"),
        ("gap=-1", "-1"),
        ("gap=0", "0"),
        ("gap=inf", "inf"),
    ],
)
def test_parse_overrides_refusals(item: str, shown: str) -> None:
    with pytest.raises(ParameterError) as info:
        parse_overrides([item])
    assert shown in str(info.value)
