"""The budget's acceleration terms against the exact re-solve and the simulator."""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import OperatingPoint, mode_matched_point, rate_error_rad_s
from cberb_ros.model.acceleration import DEVICE_AXES
from cberb_ros.model.acceleration import STANDARD_GRAVITY_M_S2 as G0
from cberb_ros.model.thermal import SILICON
from cberb_ros.sensor import IDEAL, FmGyroSimulator, NoiseSettings
from cberb_ros.sensor.budget import ACCELERATION_KEYS, budget
from cberb_ros.sensor.diagnostics import error_budget_values
from cberb_ros.sensor.temperature import TemperatureSettings


def _unit(j: int, f: float) -> tuple[float, float, float]:
    out = [0.0, 0.0, 0.0]
    out[j] = f
    return (out[0], out[1], out[2])


@pytest.mark.parametrize(
    ("point", "rate"), [("matched", 10.0), ("matched", -3.0), ("mismatched", 30.0)]
)
def test_g_sensitivity_is_the_exact_re_solve_derivative(point: str, rate: float) -> None:
    """First order (analytic dk/df through the budget's differences) vs central differences
    of the exact re-solve at 0.001 g: 1e-3 relative."""
    op = (
        mode_matched_point(vdc_sense=5.0)
        if point == "matched"
        else OperatingPoint(vdc_drive=10.0, vdc_sense=5.0)
    )
    b = budget(op, NoiseSettings(), rate_rad_s=rate)
    h = 0.001 * G0
    for j, axis in enumerate(DEVICE_AXES):
        up = rate_error_rad_s(op, _unit(j, h), rate)
        fd = (up - rate_error_rad_s(op, _unit(j, -h), rate)) / (2 * h)
        assert_allclose(b.acceleration["g_sensitivity_rad_s_per_m_s2"][axis], fd, rtol=1e-3)


def test_matched_point_g2_and_dead_band_describe_the_error() -> None:
    """At the default matched point: the error at 0.1 g is the first- plus second-order
    terms (to 2 %), the g^2 term dominates at 1 g laterally (the reopened split; the axial
    load moves both modes alike and stays first order), and at zero rate the ideal sensor
    reads the dead band times |f| (to 1 %, both signs: V-shaped)."""
    op = mode_matched_point(vdc_sense=5.0)
    b = budget(op, NoiseSettings())
    first = b.acceleration["g_sensitivity_rad_s_per_m_s2"]
    second = b.acceleration["g2_sensitivity_rad_s_per_m2_s4"]
    dead = b.acceleration["g_dead_band_rad_s_per_m_s2"]
    for j, axis in enumerate(DEVICE_AXES):
        f = 0.1 * G0
        for sign in (1.0, -1.0):
            got = rate_error_rad_s(op, _unit(j, sign * f), 10.0)
            assert_allclose(got, first[axis] * sign * f + second[axis] * f * f, rtol=2e-2)
        at_1g = b.acceleration["g_rate_error_at_1g_rad_s"][axis]
        if axis == "axial":
            assert abs(second[axis] * G0 * G0) < abs(first[axis] * G0)
        else:
            assert abs(second[axis] * G0 * G0) > 10 * abs(first[axis] * G0)
        assert_allclose(at_1g, [rate_error_rad_s(op, _unit(j, s * G0), 10.0) for s in (1, -1)])
        for sign in (1.0, -1.0):
            sim = FmGyroSimulator(op, IDEAL, acceleration_m_s2=_unit(j, sign * 0.1 * G0))
            assert_allclose(sim.step(0.0).rate_estimate_rad_s, dead[axis] * 0.1 * G0, rtol=1e-2)
    # Drive is the most sensitive axis at the default point (its bias is the larger).
    assert dead["drive"] > dead["sense"] > dead["axial"]


def test_g2_is_none_where_one_g_leaves_no_rate() -> None:
    """Mismatched at 10 rad/s, 1 g along sense closes the split below the rest split."""
    b = budget(OperatingPoint(vdc_drive=10.0, vdc_sense=5.0), NoiseSettings(), rate_rad_s=10.0)
    assert b.acceleration["g2_sensitivity_rad_s_per_m2_s4"]["sense"] is None
    assert b.acceleration["g_rate_error_at_1g_rad_s"]["sense"] is None
    assert b.as_dict()["g2_sensitivity_rad_s_per_m2_s4"]["sense"] is None


def test_diagnostics_carry_the_acceleration_terms() -> None:
    op = mode_matched_point(vdc_sense=5.0)
    values = dict(error_budget_values(op, NoiseSettings(), SILICON, TemperatureSettings()))
    b = budget(op, NoiseSettings())
    for axis in DEVICE_AXES:
        assert float(values[f"g_sensitivity_{axis}_rad_s_per_m_s2"]) == pytest.approx(
            b.acceleration[ACCELERATION_KEYS[0]][axis], rel=1e-8
        )
        assert f"g2_sensitivity_{axis}_rad_s_per_m2_s4" in values
        assert f"g_dead_band_{axis}_rad_s_per_m_s2" in values
