"""The acceleration the sensor feels: frames, the per-sample cubics, the simulator's use of it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cberb_ros.model import (
    OperatingPoint,
    ParameterError,
    loaded_point,
    mode_matched_point,
    rate_error_rad_s,
)
from cberb_ros.model.acceleration import STANDARD_GRAVITY_M_S2 as G0
from cberb_ros.model.gyroscopic import frequency_pair_scalar
from cberb_ros.sensor import IDEAL, FmGyroSimulator, NoiseSettings
from cberb_ros.sensor.acceleration import acceleration_model, device_axes, to_device_frame

FIELDS = ("lower_hz", "upper_hz", "whirl", "rate_estimate_rad_s", "valid")


@pytest.fixture(scope="module")
def matched() -> OperatingPoint:
    return mode_matched_point(vdc_sense=5.0)


def test_device_frame_is_cyclic_from_the_sensitive_axis() -> None:
    a = np.array([1.0, 2.0, 3.0])
    assert device_axes("x") == (0, 1, 2)
    assert_array_equal(to_device_frame(a, "x"), [1.0, 2.0, 3.0])
    assert_array_equal(to_device_frame(a, "y"), [2.0, 3.0, 1.0])
    assert_array_equal(to_device_frame(a, "z"), [3.0, 1.0, 2.0])
    assert_array_equal(to_device_frame(np.stack([a, 2 * a]), "z"), [[3, 1, 2], [6, 2, 4]])
    with pytest.raises(ParameterError, match="sensitive_axis"):
        device_axes("w")
    with pytest.raises(ParameterError, match="shape"):
        to_device_frame([1.0, 2.0], "x")


def _pair_error_hz(op: OperatingPoint, f: tuple[float, float, float], rate: float) -> float:
    """|model - exact| of the (lower, upper) pair at this device-frame force and rate."""
    c = op.coefficients
    zero = loaded_point(op, (0.0, 0.0, 0.0)).coefficients
    exact = loaded_point(op, f).coefficients
    dkp, dkq = acceleration_model(op, "x").shift(*f)
    p_ex = frequency_pair_scalar(
        c, op.time_ref_s, rate, c.k_p + (exact.k_p - zero.k_p), c.k_q + (exact.k_q - zero.k_q)
    )
    p_m = frequency_pair_scalar(c, op.time_ref_s, rate, c.k_p + dkp, c.k_q + dkq)
    assert p_ex is not None and p_m is not None
    return max(abs(p_ex[0] - p_m[0]), abs(p_ex[1] - p_m[1]))


@pytest.mark.parametrize(
    ("vdc_drive", "vdc_sense", "axis_hz", "cube_hz"),
    [(None, 5.0, 1.2e-5, 2e-5), (10.0, 5.0, 1.2e-5, 2e-5), (None, 20.0, 2e-4, 2e-4)],
)
def test_cubics_match_the_exact_re_solve_over_16g(
    vdc_drive: float | None, vdc_sense: float, axis_hz: float, cube_hz: float
) -> None:
    """Per-sample model vs the exact static re-solve, +/- 16 g along each device axis and at
    the 16 g cube's corners and faces, in frequency at 0 and 10 rad/s.

    Measured at the default point: 1.1e-5 Hz along an axis, 1.7e-5 Hz in the cube, against
    shifts of up to 8.8 Hz (1.7e-7 Hz within 1 g); 1.5e-4 Hz at 20 V (shifts of 30 Hz).
    """
    op = (
        mode_matched_point(vdc_sense=vdc_sense)
        if vdc_drive is None
        else OperatingPoint(vdc_drive=vdc_drive, vdc_sense=vdc_sense)
    )
    span = 16 * G0
    for rate in (0.0, 10.0):
        for j in range(3):
            for a in np.linspace(-span, span, 9):
                f = [0.0, 0.0, 0.0]
                f[j] = float(a)
                assert _pair_error_hz(op, (f[0], f[1], f[2]), rate) < axis_hz
        for f in itertools.product((-span, 0.0, span), repeat=3):
            assert _pair_error_hz(op, f, rate) < cube_hz
    # The shift itself is large against those errors.
    c = op.coefficients
    dkp, dkq = acceleration_model(op, "x").shift(0.0, 0.0, span)
    moved = frequency_pair_scalar(c, op.time_ref_s, 0.0, c.k_p + dkp, c.k_q + dkq)
    rest = frequency_pair_scalar(c, op.time_ref_s, 0.0, c.k_p, c.k_q)
    assert moved is not None and rest is not None
    assert abs(moved[1] - rest[1]) > 5.0


def test_shift_and_shifts_agree_bit_for_bit(matched: OperatingPoint) -> None:
    am = acceleration_model(matched, "z")
    acc = np.random.default_rng(2).normal(0.0, 50.0, (500, 3))
    p, q = am.shifts(acc)
    scalar = np.array([am.shift(*row) for row in acc])
    assert_array_equal(p, scalar[:, 0])
    assert_array_equal(q, scalar[:, 1])


def test_ideal_simulator_reports_the_exact_rate_error(matched: OperatingPoint) -> None:
    """Ideal sensor, constant 1 g along each sensor axis with sensitive_axis z: the estimate's
    error is the exact re-solve's, to 1e-6 rad/s or 1e-5 of it (seen 3.6e-7 rad/s on 0.64
    rad/s; the axial error, 1.5e-6 rad/s, to the last bit)."""
    for j in range(3):
        acc = [0.0, 0.0, 0.0]
        acc[j] = G0
        sim = FmGyroSimulator(matched, IDEAL, sensitive_axis="z", acceleration_m_s2=acc)
        for rate in (2.0, 10.0):
            got = sim.step(rate).rate_estimate_rad_s - rate
            want = rate_error_rad_s(matched, to_device_frame(acc, "z"), rate)
            assert_allclose(got, want, rtol=1e-5, atol=1e-6 if j < 2 else 1e-12)
            assert abs(want) > 1e-6  # every axis moves the estimate here


def test_no_acceleration_leaves_the_output_unchanged(matched: OperatingPoint) -> None:
    """Without an acceleration the simulator is the acceleration-free model, bit for bit; a
    constant set and then cleared returns to it."""
    rates = 3.0 * np.sin(np.arange(2000) / 50.0)
    ref = FmGyroSimulator(matched, NoiseSettings(), seed=9).simulate(rates)
    sim = FmGyroSimulator(matched, NoiseSettings(), seed=9, acceleration_m_s2=None)
    got = sim.simulate(rates)
    for name in FIELDS:
        assert_array_equal(getattr(ref, name), getattr(got, name))
    sim = FmGyroSimulator(matched, IDEAL, acceleration_m_s2=(0.0, 0.0, G0))
    moved = sim.step(1.0).rate_estimate_rad_s
    sim.set_acceleration(None)
    assert sim.step(1.0).rate_estimate_rad_s == FmGyroSimulator(matched, IDEAL).step(1.0)[4]
    assert moved != sim.step(1.0).rate_estimate_rad_s
    assert sim.acceleration_m_s2 is None


def test_per_sample_acceleration_overrides_the_constant(matched: OperatingPoint) -> None:
    a = FmGyroSimulator(matched, IDEAL, acceleration_m_s2=(0.0, 5.0, 0.0))
    b = FmGyroSimulator(matched, IDEAL)
    assert a.step(2.0, (1.0, 2.0, 3.0)) == b.step(2.0, (1.0, 2.0, 3.0))
    m = a.simulate([2.0, 2.0])
    assert_array_equal(m.lower_hz, b.simulate([2.0, 2.0], (0.0, 5.0, 0.0)).lower_hz)


def test_bad_acceleration_is_refused(matched: OperatingPoint) -> None:
    sim = FmGyroSimulator(matched, NoiseSettings())
    with pytest.raises(ParameterError, match="acceleration"):
        sim.step(1.0, (math.nan, 0.0, 0.0))
    with pytest.raises(ParameterError, match="acceleration"):
        sim.simulate([1.0, 2.0], np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="acceleration"):
        sim.simulate([1.0], [[math.inf, 0.0, 0.0]])
    with pytest.raises(ParameterError, match="acceleration"):
        FmGyroSimulator(matched, acceleration_m_s2=(1.0, 2.0))
    with pytest.raises(ParameterError, match="sensitive_axis"):
        FmGyroSimulator(matched, sensitive_axis="q")


def test_mode_match_tracking_pulls_back_a_constant_acceleration(matched: OperatingPoint) -> None:
    """The loop holds the rest detuning, so a constant 1 g along drive (0.148 rad/s of error
    at 10 rad/s without it) leaves 1e-5 rad/s after 10 s at 200 Hz (seen 8.6e-7)."""
    from cberb_ros.sensor.temperature import TemperatureSettings

    acc = (0.0, 0.0, G0)
    loop = FmGyroSimulator(
        matched,
        IDEAL,
        temperature=TemperatureSettings(mode_match_tracking=True),
        acceleration_m_s2=acc,
    )
    free = FmGyroSimulator(matched, IDEAL, acceleration_m_s2=acc)
    for _ in range(2000):
        tracked, untracked = loop.step(10.0), free.step(10.0)
    assert abs(untracked.rate_estimate_rad_s - 10.0) > 0.1
    assert abs(tracked.rate_estimate_rad_s - 10.0) < 1e-5


def test_a_bias_near_pull_in_narrows_the_span_instead_of_failing() -> None:
    """At 99.5 % of pull-in 16 g would pull the body in: the fit takes 4 g (halving), and the
    simulator keeps running under acceleration."""
    vpi = OperatingPoint().sense.pull_in_v
    op = OperatingPoint(vdc_drive=0.0, vdc_sense=0.995 * vpi)
    assert acceleration_model(op, "x").span_m_s2 == pytest.approx(4 * G0)
    sample = FmGyroSimulator(op, IDEAL).step(0.0, (0.0, -G0, 0.0))
    assert math.isfinite(sample.lower_hz) and math.isfinite(sample.upper_hz)
