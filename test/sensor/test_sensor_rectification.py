"""The estimate's mean near zero rate: Monte Carlo of the simulator against the closed forms.

The simulator (trackers, whirl, error streams, estimator) and ``sensor.rectification`` (df/dV,
the noise model's constants, Bessel and Gamma functions) are independent paths to the same
number. The near-zero tests pair each rate with a reference rate of 1 rad/s on the same seed:
the trackers' noise enters the estimate linearly with the same sign at both, so it cancels in
the difference and leaves the detuning's share, which is the effect.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.simulate import make_unit
from cberb_ros.model import coupled_frequencies
from cberb_ros.nodes.robot_chain import PRODUCT_GYRO
from cberb_ros.robot.trajectory import standard_trajectory
from cberb_ros.sensor import FmGyroSimulator
from cberb_ros.sensor.budget import budget_of
from cberb_ros.sensor.estimation import split_std_hz
from cberb_ros.sensor.rectification import (
    dead_band_rectification_rad_s,
    matched_slope_hz_per_rad_s,
    near_zero_bias_rad_s,
    rest_rectification_rad_s,
    rest_split_std_hz,
    zero_rate_rectification_rad_s,
)
from cberb_ros.sensor.settings import defaults

FS_HZ = 200.0
SAMPLES = 4000  # 20 s at 200 Hz
REFERENCE_RAD_S = 1.0  # far enough from zero that its own share is 1e-9 rad/s
MISMATCHED: Mapping[str, Any] = {"mode_match": False, "vdc_drive": 10.0}


def _config(overrides: Mapping[str, Any]) -> GyroConfig:
    return GyroConfig.from_parameters({**defaults(), "publish_rate": FS_HZ, **overrides})


def _sim(config: GyroConfig, seed: int) -> FmGyroSimulator:
    """gyro_sim's simulator for this configuration (``bags.simulate.make_simulator``), seeded."""
    return FmGyroSimulator(
        config.operating_point(),
        config.noise,
        sample_rate_hz=FS_HZ,
        seed=seed,
        thermal=config.thermal,
        temperature=config.temperature,
    )


def _sigma_hz(config: GyroConfig, elapsed_s: float = 0.0) -> float:
    return rest_split_std_hz(
        config.operating_point(),
        config.noise,
        thermal=config.thermal,
        temperature=config.temperature,
        sample_rate_hz=FS_HZ,
        elapsed_s=elapsed_s,
    )


@pytest.mark.parametrize(
    ("overrides", "seeds", "rtol"),
    [
        # Without the loop the slow 1/f processes hold a different detuning per seed: the
        # seed-to-seed spread is 3 % of the effect at 100 seeds, so 10 % is > 3 standard errors.
        ({}, 100, 0.10),
        # The loop removes the slow part; 20 seeds give a standard error of 0.5 %.
        (PRODUCT_GYRO, 20, 0.02),
    ],
    ids=["default", "product"],
)
def test_near_zero_bias_matches_the_closed_form(
    overrides: Mapping[str, Any], seeds: int, rtol: float
) -> None:
    config = _config(overrides)
    rates = np.array([1e-5, 1e-4, 1e-3, 1e-2])
    diff = np.empty((seeds, rates.size))
    for seed in range(seeds):
        ref = _sim(config, seed).simulate(np.full(SAMPLES, REFERENCE_RAD_S))
        ref_err = float(np.mean(ref.rate_estimate_rad_s)) - REFERENCE_RAD_S
        for j, rate in enumerate(rates):
            m = _sim(config, seed).simulate(np.full(SAMPLES, rate))
            # At the matched point no pair falls below the rest split: the floor never acts.
            assert m.valid.all() and np.count_nonzero(m.rate_estimate_rad_s == 0.0) == 0
            diff[seed, j] = float(np.mean(m.rate_estimate_rad_s)) - rate - ref_err
    op = config.operating_point()
    slope = matched_slope_hz_per_rad_s(op)
    # Without the loop the references' random walk widens the detuning over the run.
    elapsed = np.linspace(0.0, (SAMPLES - 1) / FS_HZ, 41)
    closed = np.mean(
        [
            near_zero_bias_rad_s(rates, s, slope) - near_zero_bias_rad_s(REFERENCE_RAD_S, s, slope)
            for s in (_sigma_hz(config, e) for e in elapsed)
        ],
        axis=0,
    )
    measured = diff.mean(axis=0)
    print(f"near-zero bias at {rates} rad/s: {measured} (closed form {closed})")  # pytest -s
    assert_allclose(measured, closed, rtol=rtol)
    # The size the documentation quotes: 1.2e-4 rad/s at 1e-5 rad/s (default), 7.8e-5 (loop).
    assert 5e-5 < closed[0] < 2e-4


def test_negative_rates_mirror_positive_ones_bit_for_bit() -> None:
    config = _config({})
    for rate in (1e-4, 0.03):
        up = _sim(config, 3).simulate(np.full(SAMPLES, rate))
        down = _sim(config, 3).simulate(np.full(SAMPLES, -rate))
        assert_array_equal(down.rate_estimate_rad_s, -up.rate_estimate_rad_s)
        assert_array_equal(down.whirl, -up.whirl)


@pytest.mark.parametrize(
    ("overrides", "seeds", "samples"),
    [({}, 200, SAMPLES), (PRODUCT_GYRO, 100, 2 * SAMPLES)],
    ids=["default", "product"],
)
def test_the_estimate_at_exactly_zero_rate_is_unbiased(
    overrides: Mapping[str, Any], seeds: int, samples: int
) -> None:
    """Regression: a whirl fixed at +1 at rest read the detuning's split as +1.3e-4 rad/s
    (default) and +8.7e-5 rad/s (the installed config's loop)."""
    config = _config(overrides)
    means = [
        float(np.mean(_sim(config, seed).simulate(np.zeros(samples)).rate_estimate_rad_s))
        for seed in range(seeds)
    ]
    # The trackers' noise spreads each seed's mean by 8.5e-5 rad/s (20 s); without the loop
    # each seed also reads its own slow detuning (1/f, random walk), of either sign, 1e-4.
    se = float(np.std(means, ddof=1)) / math.sqrt(seeds)
    print(f"mean estimate at rest: {np.mean(means):+.2e} +- {se:.1e} rad/s")
    assert abs(float(np.mean(means))) < 4.0 * se
    slope = matched_slope_hz_per_rad_s(config.operating_point())
    fixed_plus_one = rest_rectification_rad_s(_sigma_hz(config), slope)
    assert fixed_plus_one > 8.0 * se  # what a whirl fixed at +1 reads: well outside


def test_at_rest_the_estimate_is_the_signed_detuning() -> None:
    """Without tracker noise nothing swaps: the whirl at rest says which mode is lower and the
    estimate is the split over the slope with that sign. A held detuning (here 1 K either
    way, the budget's dead band per kelvin) reads one steady rate of its own sign."""
    quiet = {"white_noise_hz_per_sqrt_hz": 0.0, "thermomechanical_noise": False}
    readings = []
    for temperature_k in (299.0, 301.0):
        config = _config({**quiet, "temperature_k": temperature_k})
        m = _sim(config, 1).simulate(np.zeros(SAMPLES))
        est = m.rate_estimate_rad_s
        slope = matched_slope_hz_per_rad_s(config.operating_point())
        assert_array_equal(np.sign(est), m.whirl)
        # The mean frequency moves 29 ppm/K with the temperature, the inversion with it.
        assert_allclose(np.abs(est), (m.upper_hz - m.lower_hz) / slope, rtol=1e-4)
        assert len(set(m.whirl.tolist())) == 1  # 1 K of detuning outweighs the noise's
        readings.append(float(np.mean(est)))
    dead_band = budget_of(defaults()).dead_band_rad_s_per_k
    # Opposite signs, the dead band's size (first order in the kelvin: within 5 %).
    assert readings[0] * readings[1] < 0
    assert_allclose(np.abs(readings), dead_band, rtol=0.05)


@pytest.mark.parametrize("overrides", [{}, PRODUCT_GYRO], ids=["default", "product"])
def test_rest_samples_are_the_same_split_any_way(overrides: Mapping[str, Any]) -> None:
    """The whirl at rest from each sample's own detuning: step and simulate, however split,
    give one record."""
    config = _config(overrides)
    rng = np.random.default_rng(5)
    rates = np.where(rng.random(3000) < 0.5, 0.0, 0.2)
    whole = _sim(config, 9).simulate(rates)
    parts = _sim(config, 9)
    chunks = [parts.simulate(rates[:7]), parts.simulate(rates[7:1500])]
    steps = [parts.step(float(r)) for r in rates[1500:1600]]
    chunks.append(parts.simulate(rates[1600:]))
    stepped = np.array([s.rate_estimate_rad_s for s in steps])
    est = np.concatenate([chunks[0].rate_estimate_rad_s, chunks[1].rate_estimate_rad_s, stepped])
    est = np.concatenate([est, chunks[2].rate_estimate_rad_s])
    whirl = np.concatenate(
        [chunks[0].whirl, chunks[1].whirl, np.array([s.whirl for s in steps]), chunks[2].whirl]
    )
    assert_array_equal(est, whole.rate_estimate_rad_s)
    assert_array_equal(whirl, whole.whirl)
    assert set(whole.whirl[rates == 0.0].tolist()) == {-1, 1}


def test_at_the_mismatched_point_the_tracker_noise_rectifies() -> None:
    config = _config(MISMATCHED)
    op = config.operating_point()
    rate = 1e-4  # deep in the dead band: its own split is 5e-12 Hz
    means, zeros = [], []
    for seed in range(20):
        m = _sim(config, seed).simulate(np.full(SAMPLES, rate))
        means.append(float(np.mean(m.rate_estimate_rad_s)))
        zeros.append(float(np.mean(m.rate_estimate_rad_s == 0.0)))
        assert m.valid.all()
    expected = zero_rate_rectification_rad_s(
        op,
        config.noise,
        thermal=config.thermal,
        temperature=config.temperature,
        sample_rate_hz=FS_HZ,
    )
    # The spread over 20 seeds is 0.5 % of the mean.
    print(f"mismatched step: {np.mean(means):.4f} rad/s (closed form {expected:.4f})")
    assert_allclose(np.mean(means), expected, rtol=0.02)
    assert 0.7 < expected < 0.85
    # Half the pairs fall below the rest split and the floor reads them as 0.
    assert_allclose(np.mean(zeros), 0.5, atol=0.01)


def test_the_budget_reports_the_zero_rate_rectification() -> None:
    values = {**defaults(), **PRODUCT_GYRO}
    b = budget_of(values).as_dict()
    config = _config(PRODUCT_GYRO)
    slope = matched_slope_hz_per_rad_s(config.operating_point())
    assert_allclose(b["rest_split_std_hz"], _sigma_hz(config), rtol=1e-12)
    assert_allclose(
        b["zero_rate_rectification_rad_s"],
        rest_rectification_rad_s(_sigma_hz(config), slope),
        rtol=1e-12,
    )
    # The limit of the near-zero form just above zero.
    assert_allclose(
        near_zero_bias_rad_s(1e-12, _sigma_hz(config), slope),
        b["zero_rate_rectification_rad_s"],
        rtol=1e-6,
    )
    mismatched = _config(MISMATCHED)
    op = mismatched.operating_point()
    noise_hz = split_std_hz(op, mismatched.noise, 300.0, FS_HZ)
    assert_allclose(
        budget_of({**defaults(), **MISMATCHED}).as_dict()["zero_rate_rectification_rad_s"],
        dead_band_rectification_rad_s(
            float(coupled_frequencies(op, 0.0).split_hz),
            math.hypot(noise_hz, _sigma_hz(mismatched)),
            matched_slope_hz_per_rad_s(op),
        ),
        rtol=1e-9,
    )


def test_the_ahrs_script_at_rest_reads_no_mean_rate() -> None:
    """The symptom: `cberb ahrs`'s three-axis gyro (installed config, no acceleration) on the
    120 s script at 100 Hz, whose yaw rate is exactly 0 for 75 % of it. A whirl fixed at +1
    at rest read +0.0033 deg/s on z averaged over the run, 0.75 x the step across zero."""
    fs = 100.0
    t = np.arange(int(120.0 * fs)) / fs
    rate = standard_trajectory(120.0).at(t).angular_velocity_rad_s
    assert_allclose(np.mean(rate[:, 2] == 0.0), 0.75, atol=1e-3)
    errors = []
    for seed in range(40):
        config = GyroConfig.from_parameters(
            {
                **defaults(),
                **PRODUCT_GYRO,
                "sensitive_axis": "xyz",
                "publish_rate": fs,
                "seed": seed,
            }
        )
        z = make_unit(config).simulate(rate)[2]
        errors.append(float(np.mean(z.rate_estimate_rad_s - rate[:, 2])))
    mean = float(np.mean(errors))
    se = float(np.std(errors, ddof=1)) / math.sqrt(len(errors))
    print(
        f"z mean error over the script: {math.degrees(mean):+.5f} +- {math.degrees(se):.5f} deg/s"
    )
    assert abs(mean) < 4.0 * se
    b = budget_of({**defaults(), **PRODUCT_GYRO, "publish_rate": fs})
    assert 0.75 * b.zero_rate_rectification_rad_s > 6.0 * se  # a fixed +1 would fail
