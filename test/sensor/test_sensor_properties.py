"""Property-based tests of the per-sample sensor path (no rclpy): random commands through
``FmGyroSimulator.step``, random frequency pairs through ``RateEstimator`` and random
profiles. Nothing escapes as an exception other than a refusal with a reason; every output
is finite.

The nodes' parameter validation, which needs rclpy, is in test/soak/test_soak_properties.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cberb_ros.model import DeviceParameters, OperatingPoint
from cberb_ros.model.errors import ParameterError
from cberb_ros.sensor import (
    VARIANCE_FLOOR_RAD2_S2,
    FmGyroSimulator,
    NoiseSettings,
    RateEstimator,
    RateProfile,
    build_operating_point,
)

DEVICE = DeviceParameters()
MATCHED = build_operating_point(DEVICE, vdc_drive=10.0, vdc_sense=5.0, mode_match=True)
MISMATCHED = OperatingPoint(DEVICE, 0.0, 0.0)

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e300, 1.7976931348623157e308]),
    st.floats(min_value=-50.0, max_value=50.0),
)
commands = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 2.0, -2.0, 9.2e4, -9.3e4, 1e6, 1e300, -1e308]),
    st.floats(min_value=-100.0, max_value=100.0),
)


@settings(max_examples=400, deadline=None)
@given(
    rates=st.lists(commands, min_size=1, max_size=40),
    matched=st.booleans(),
    noisy=st.booleans(),
    white=st.sampled_from([0.0, 1e-4, 1e-2, 10.0]),
    seed=st.integers(min_value=0, max_value=2**31 - 1),
)
def test_step_outputs_stay_finite(
    rates: list[float], matched: bool, noisy: bool, white: float, seed: int
) -> None:
    op = MATCHED if matched else MISMATCHED
    noise = NoiseSettings(enabled=noisy, white_noise_hz_per_sqrt_hz=white)
    sim = FmGyroSimulator(op, noise, sample_rate_hz=1000.0, seed=seed)
    for rate in rates:
        try:
            s = sim.step(rate)
        except ParameterError as exc:  # the node drops these before they reach step()
            assert not math.isfinite(rate) and "rate_rad_s" in str(exc)
            continue
        assert math.isfinite(rate)
        assert all(math.isfinite(x) for x in (s.lower_hz, s.upper_hz, s.rate_estimate_rad_s))
        assert 0.0 < s.lower_hz <= s.upper_hz
        assert math.isfinite(s.rate_variance) and s.rate_variance >= VARIANCE_FLOOR_RAD2_S2
        assert abs(s.rate_rad_s) <= sim.max_rate_rad_s
        assert s.clamped == (abs(rate) > sim.max_rate_rad_s)
        assert s.whirl in (-1, 0, 1)
        if not s.valid:
            assert s.rate_estimate_rad_s == 0.0


pair_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e4, max_value=2e4),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, float(MATCHED.sense.pull_in_v)]),
)


# Pairs near 1e308 overflow inside the inversion (numpy warns); the results must still be finite.
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@settings(max_examples=1500, deadline=None)
@given(
    lower=pair_values,
    upper=pair_values,
    whirl=st.sampled_from([-1, 0, 1]),
    matched=st.booleans(),
    noisy=st.booleans(),
)
def test_estimate_outputs_stay_finite(
    lower: float, upper: float, whirl: int, matched: bool, noisy: bool
) -> None:
    est = RateEstimator(MATCHED if matched else MISMATCHED, NoiseSettings(enabled=noisy))
    rate, ok = est.estimate(np.array([lower]), np.array([upper]), whirl)
    assert np.isfinite(rate).all()
    if not ok[0]:
        assert rate[0] == 0.0
    var = est.variance_from_pair(lower, upper)
    assert np.isfinite(var).all() and (var >= VARIANCE_FLOOR_RAD2_S2).all()
    # The nodes' per-sample path: the scalar form, finite and refusing the same pairs.
    scalar, scalar_ok = est.estimate_scalar(lower, upper, whirl)
    assert math.isfinite(scalar) and scalar_ok == bool(ok[0]), (scalar, scalar_ok, rate, ok)


@settings(max_examples=1000, deadline=None)
@given(
    kind=st.sampled_from(["none", "constant", "step", "sine", "ramp"]),
    amplitude=floats,
    period=floats,
    offset=floats,
    t=st.one_of(st.floats(min_value=0.0, max_value=1e9), st.sampled_from([0.0, 1e-9, 1.0])),
)
def test_accepted_profiles_give_finite_rates(
    kind: str, amplitude: float, period: float, offset: float, t: float
) -> None:
    try:
        profile = RateProfile(kind, amplitude, period, offset)
    except ParameterError as exc:
        assert str(exc).strip()
        return
    assert math.isfinite(profile.at(t)), (profile, t)
    assert np.isfinite(profile(np.array([t, 2 * t]))).all(), (profile, t)
