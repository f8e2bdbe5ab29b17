"""What a truth vector applies: components on the sensitive axes, the applied vector, finiteness."""

from __future__ import annotations

import math

import pytest

from cberb_ros.model.errors import ParameterError
from cberb_ros.sensor import settings as st
from cberb_ros.sensor.truth import applied_vector, finite, rates_on_axes


@pytest.mark.parametrize(("axes", "expected"), [("x", (1.0,)), ("y", (-2.0,)), ("z", (3.5,))])
def test_rates_on_axes_pick_the_sensitive_component(axes: str, expected: tuple[float]) -> None:
    assert rates_on_axes((1.0, -2.0, 3.5), axes) == expected


def test_several_axes_in_their_order() -> None:
    assert rates_on_axes((1.0, -2.0, 3.5), "xyz") == (1.0, -2.0, 3.5)
    assert rates_on_axes((1.0, -2.0, 3.5), "zx") == (3.5, 1.0)
    assert applied_vector((4.0, 5.0), "zx") == (5.0, 0.0, 4.0)


@pytest.mark.parametrize(("axes", "expected"), [("x", (7.0, 0.0, 0.0)), ("z", (0.0, 0.0, 7.0))])
def test_applied_vector_is_zero_off_the_sensitive_axis(
    axes: str, expected: tuple[float, float, float]
) -> None:
    assert applied_vector((7.0,), axes) == expected


def test_applied_vector_needs_one_rate_per_axis() -> None:
    with pytest.raises(ValueError):
        applied_vector((1.0, 2.0), "x")


def test_finite_over_every_component_of_every_vector() -> None:
    assert finite((1.0, 2.0, 3.0), None)
    assert finite((0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
    for bad in (math.nan, math.inf, -math.inf):
        assert not finite((0.0, bad, 0.0))
        assert not finite((0.0, 0.0, 0.0), (bad, 0.0, 0.0))


def test_input_and_timeout_settings() -> None:
    s = st.setting("input")
    assert s.default == "command" and s.read_only and s.nodes == (st.GYRO_SIM,)
    assert s.choices == ("command", "imu", "odometry")
    with pytest.raises(ParameterError, match="allowed: command, imu, odometry"):
        s.check("gazebo")
    t = st.setting("truth_timeout_s")
    assert t.check(0.25) == 0.25 and not t.read_only
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ParameterError, match="truth_timeout_s"):
            t.check(bad)
