"""The Fusion AHRS wrapper and the error metrics, against closed forms and the noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model.errors import ParameterError
from cberb_ros.robot.attitude import run_filter
from cberb_ros.robot.comparison import bias_heading_drift_rad, white_noise_prediction
from cberb_ros.robot.gaussian_imu import GaussianGyro, GaussianGyroNoise, stddev_for_arw
from cberb_ros.robot.metrics import attitude_errors, interpolate_attitude, summarise
from cberb_ros.robot.quaternion import from_rotation_vector, multiply
from cberb_ros.robot.trajectory import standard_trajectory

FS = 200.0


def _record(duration_s: float) -> tuple[np.ndarray, object]:
    traj = standard_trajectory(duration_s)
    t = np.arange(round(duration_s * FS) + 1) / FS
    return t, traj.at(t)


def test_metrics_split_a_known_error_into_heading_and_tilt() -> None:
    truth = from_rotation_vector(np.array([[0.2, -0.3, 1.0], [0.0, 0.1, -2.0]]))
    yawed = multiply(from_rotation_vector([0.0, 0.0, 0.1]), truth)  # world-frame yaw error
    e = attitude_errors([0.0, 1.0], yawed, truth)
    assert_allclose(e.heading_rad, 0.1, atol=1e-12)
    assert_allclose(e.tilt_rad, 0.0, atol=1e-7)
    assert_allclose(e.attitude_rad, 0.1, atol=1e-12)
    tilted = multiply(from_rotation_vector([0.05, 0.0, 0.0]), truth)  # about world x
    e = attitude_errors([0.0, 1.0], tilted, truth)
    assert_allclose(e.tilt_rad, 0.05, atol=1e-12)
    assert_allclose(e.attitude_rad, 0.05, atol=1e-12)
    assert np.all(np.abs(e.heading_rad) < 0.01)  # the twist of a tilt is second order
    s = summarise(e)
    assert s.samples == 2 and s.tilt_final_rad == pytest.approx(0.05)


def test_interpolation_is_exact_on_the_samples_and_slerps_between() -> None:
    t, state = _record(4.0)
    q = state.orientation
    assert_allclose(
        interpolate_attitude(t[::7], t, q), np.where(q[::7, :1] < 0, -q[::7], q[::7]), atol=1e-12
    )
    mid = interpolate_attitude(t[:-1] + 0.5 / FS, t, q)
    exact = standard_trajectory(4.0).at(t[:-1] + 0.5 / FS).orientation
    # Slerp holds the rate constant over a step: the error is the angular acceleration's,
    # alpha dt^2 / 8 at most (the 4 s script's fastest turn: 2 pi angle / T^2).
    alpha = max(
        2 * math.pi * abs(seg.angle_rad) / seg.duration_s**2
        for seg in standard_trajectory(4.0).segments
    )
    worst = np.max(attitude_errors(t[:-1], mid, exact).attitude_rad)
    assert 0.5 < worst / (alpha / FS**2 / 8) < 1.01
    with pytest.raises(ParameterError, match="within the reference"):
        interpolate_attitude([5.0], t, q)


def test_ideal_gyro_keeps_the_attitude() -> None:
    t, s = _record(60.0)
    q = run_filter(s.angular_velocity_rad_s, s.specific_force_m_s2, t, initial=s.orientation[0])
    e = summarise(attitude_errors(t, q, s.orientation))
    # Fusion's first-order, single-precision integration of the 60 s script's turns.
    assert abs(e.heading_final_rad) < 1e-4
    assert e.attitude_rms_rad < 1e-3


def test_white_noise_errors_match_the_loop_prediction() -> None:
    """Heading: random walk N sqrt(T); tilt: the accelerometer loop's N / sqrt(K)."""
    duration, arw, gain = 60.0, 5e-4, 0.5
    t, s = _record(duration)
    finals, tilts = [], []
    for seed in range(6):
        gyro = GaussianGyro(GaussianGyroNoise(stddev_rad_s=stddev_for_arw(arw, FS)), seed=seed)
        meas = gyro.simulate(s.angular_velocity_rad_s, 1 / FS)
        q = run_filter(meas, s.specific_force_m_s2, t, gain=gain, initial=s.orientation[0])
        e = attitude_errors(t, q, s.orientation)
        finals.append(e.heading_rad[-1])
        tilts.append(np.sqrt(np.mean(e.tilt_rad[t > 10.0] ** 2)))
    predicted = white_noise_prediction(arw, duration, gain)
    # 6 random walks: their RMS is within a factor of 2 of sigma (chi, 6 dof: 0.5-1.6).
    rms_final = math.sqrt(np.mean(np.square(finals)))
    assert 0.4 < rms_final / predicted["heading_white_1sigma_final_rad"] < 1.8
    assert np.mean(tilts) == pytest.approx(predicted["tilt_white_rms_rad"], rel=0.25)


def test_constant_bias_drifts_the_heading_by_its_vertical_integral() -> None:
    t, s = _record(60.0)
    bias = np.array([0.002, -0.001, 0.004])
    q = run_filter(
        s.angular_velocity_rad_s + bias, s.specific_force_m_s2, t, initial=s.orientation[0]
    )
    e = attitude_errors(t, q, s.orientation)
    drift = bias_heading_drift_rad(t, s.orientation, bias)
    # The tilt loop takes part of the horizontal bias; the heading follows the vertical part.
    assert e.heading_rad[-1] == pytest.approx(drift[-1], rel=0.05)
    level = math.hypot(bias[0], bias[1]) / 0.5  # |b_h| / K at the final, level attitude
    assert e.tilt_rad[-1] == pytest.approx(level, rel=0.1)


def test_run_filter_refuses_mismatched_records() -> None:
    with pytest.raises(ParameterError, match="allowed"):
        run_filter(np.zeros((3, 3)), np.zeros((2, 3)), [0.0, 1.0, 2.0])
