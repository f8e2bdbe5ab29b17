"""The gz-sensors Gaussian gyro: its white noise, turn-on bias and Gauss-Markov bias."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model.errors import ParameterError
from cberb_ros.robot.baseline import cberb_arw_rad_s_per_sqrt_hz, matched_gaussian_noise
from cberb_ros.robot.gaussian_imu import (
    ADIS16448_BIAS,
    GaussianGyro,
    GaussianGyroNoise,
    stddev_for_arw,
)
from cberb_ros.robot.settings import DEFAULT_GAUSSIAN_STDDEV_RAD_S
from cberb_ros.sensor.budget import budget
from cberb_ros.sensor.settings import defaults, noise_from, operating_point_from


def test_step_and_simulate_give_the_same_numbers() -> None:
    noise = GaussianGyroNoise(0.01, 0.002, 0.001, 1e-3, 5.0)
    rates = np.random.default_rng(1).normal(size=(500, 3))
    dt = np.full(500, 0.005)
    dt[0] = 0.0  # gz-sensors: no time step on the first sample
    a = GaussianGyro(noise, seed=4)
    b = GaussianGyro(noise, seed=4)
    block = a.simulate(rates, dt)
    steps = np.array([b.step(r, float(d)) for r, d in zip(rates, dt, strict=True)])
    assert_allclose(block, steps, rtol=0, atol=1e-15)
    assert_allclose(a.bias_rad_s, b.bias_rad_s, rtol=0, atol=1e-15)
    # Varying steps take the recursive path, constant ones the linear filter: both agree.
    c = GaussianGyro(noise, seed=4)
    d = GaussianGyro(noise, seed=4)
    c.simulate(rates[:1], 0.0)
    d.simulate(rates[:1], 0.0)
    assert_allclose(
        c.simulate(rates[1:], 0.005),
        np.array([d.step(r, 0.005) for r in rates[1:]]),
        rtol=0,
        atol=1e-15,
    )


def test_turn_on_bias_has_the_mean_magnitude_and_a_random_sign() -> None:
    noise = GaussianGyroNoise(bias_mean_rad_s=0.003)
    signs = []
    for seed in range(40):
        b = GaussianGyro(noise, seed=seed).turn_on_bias_rad_s
        assert_allclose(np.abs(b), 0.003, rtol=0, atol=0)
        signs.extend(np.sign(b))
    assert 0.3 < np.mean(np.array(signs) > 0) < 0.7  # 120 fair coin flips
    spread = np.array(
        [
            GaussianGyro(GaussianGyroNoise(bias_stddev_rad_s=0.01), seed=s).turn_on_bias_rad_s
            for s in range(400)
        ]
    ).ravel()
    assert abs(np.std(spread) / 0.01 - 1) < 0.08  # 1200 draws: 2 % statistical, 4 sigma


def test_white_noise_has_stddev_per_sample_and_the_arw_it_stands_for() -> None:
    fs = 200.0
    arw = 4.0e-4
    stddev = stddev_for_arw(arw, fs)
    gyro = GaussianGyro(GaussianGyroNoise(stddev_rad_s=stddev), seed=2)
    n = 200_000
    out = gyro.simulate(np.zeros((n, 3)), 1 / fs)
    assert abs(np.std(out) / stddev - 1) < 0.01  # 600 000 samples: 0.1 % statistical
    # Angle random walk: the 1 s means of the rate have sigma N / sqrt(1 s).
    means = out[: n // 200 * 200].reshape(-1, 200, 3).mean(axis=1)
    assert abs(np.std(means) / arw - 1) < 0.05  # 3000 means: 1.3 % statistical


def test_gauss_markov_bias_is_stationary_with_sigma_sqrt_tau_over_2() -> None:
    tau, sigma, dt = 0.5, 0.02, 0.01
    noise = GaussianGyroNoise(
        dynamic_bias_stddev_rad_s_per_sqrt_s=sigma, dynamic_bias_correlation_time_s=tau
    )
    gyro = GaussianGyro(noise, seed=3)
    n = 400_000
    out = gyro.simulate(np.zeros((n, 3)), dt)[1000:]
    expected = sigma * math.sqrt(tau / 2)
    assert noise.dynamic_bias_stationary_stddev_rad_s == pytest.approx(expected)
    assert abs(np.std(out) / expected - 1) < 0.05  # ~2400 correlation times per axis x 3
    lag = round(tau / dt)
    x = out[:, 0] - out[:, 0].mean()
    rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)


def test_turn_on_bias_decays_in_the_gauss_markov_state_as_in_gz_sensors() -> None:
    noise = GaussianGyroNoise(
        bias_mean_rad_s=0.01,
        dynamic_bias_stddev_rad_s_per_sqrt_s=1e-12,
        dynamic_bias_correlation_time_s=2.0,
    )
    gyro = GaussianGyro(noise, seed=0)
    b0 = gyro.turn_on_bias_rad_s
    dt = np.full(401, 0.005)
    dt[0] = 0.0
    out = gyro.simulate(np.zeros((401, 3)), dt)
    assert_allclose(out[0], b0, atol=1e-9)
    assert_allclose(out[-1], b0 * math.exp(-2.0 / 2.0), rtol=1e-9, atol=1e-9)


def test_matched_stddev_is_the_cberb_arw_at_the_rate() -> None:
    values = defaults()
    arw = budget(operating_point_from(values), noise_from(values)).arw_rad_s_per_sqrt_hz
    assert cberb_arw_rad_s_per_sqrt_hz() == pytest.approx(arw, rel=1e-12)
    matched = matched_gaussian_noise(100.0)
    assert matched.stddev_rad_s == pytest.approx(arw * 10.0, rel=1e-12)
    assert matched.bias_stddev_rad_s == ADIS16448_BIAS.bias_stddev_rad_s
    # gaussian_imu's default stddev is the same at 200 Hz (written as a number: checked here).
    assert pytest.approx(arw * math.sqrt(200.0), rel=1e-4) == DEFAULT_GAUSSIAN_STDDEV_RAD_S


@pytest.mark.parametrize(
    "kwargs",
    [
        {"stddev_rad_s": -1.0},
        {"bias_stddev_rad_s": math.inf},
        {"dynamic_bias_correlation_time_s": -2.0},
        {"bias_mean_rad_s": math.nan},
    ],
)
def test_bad_noise_is_refused_with_the_value(kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match="allowed"):
        GaussianGyroNoise(**kwargs)
