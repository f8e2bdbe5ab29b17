"""The physical error sources: the simulated output has the Allan deviation the physics predicts.

Every prediction comes from ``cberb_ros.sensor.budget`` (closed forms carried linearly to the
rate); every measurement from ``FmGyroSimulator.simulate`` and an overlapping Allan deviation
computed by allantools, an independent implementation.
"""

from __future__ import annotations

import math

import allantools
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cberb_ros.model import DeviceParameters, OperatingPoint, mode_matched_point
from cberb_ros.model.errors import ParameterError
from cberb_ros.model.thermal import ThermalProperties
from cberb_ros.sensor import FmGyroSimulator, NoiseSettings
from cberb_ros.sensor.budget import FLICKER_ALLAN_FACTOR, budget
from cberb_ros.sensor.errors import (
    FLICKER_TIMES_S,
    build_error_model,
    flicker_allan_variance,
    gauss_markov_allan_variance,
)
from cberb_ros.sensor.temperature import TemperatureSettings

DEVICE = DeviceParameters()
RATE = 10.0  # rad/s: the budget's default rate
FIELDS = (
    "rate_rad_s",
    "lower_hz",
    "upper_hz",
    "whirl",
    "rate_estimate_rad_s",
    "valid",
    "clamped",
    "temperature_k",
)


@pytest.fixture(scope="module")
def matched() -> OperatingPoint:
    return mode_matched_point(DEVICE, vdc_sense=5.0, quality_factor=1e4)


@pytest.fixture(scope="module")
def mismatched() -> OperatingPoint:
    return OperatingPoint(DEVICE, 10.0, 5.0, quality_factor=1e4)


def _adev(error: np.ndarray, fs: float, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, ad, _, _ = allantools.oadev(error, rate=fs, data_type="freq", taus=taus)
    return np.asarray(t), np.asarray(ad)


def _arw(
    op: OperatingPoint, noise: NoiseSettings, fs: float, seconds: float, seed: int = 1
) -> float:
    """N read on the -1/2 line: sigma(tau) sqrt(tau), averaged over 1 s to 4 s."""
    m = FmGyroSimulator(op, noise, sample_rate_hz=fs, seed=seed).simulate(
        np.full(int(seconds * fs), RATE)
    )
    assert m.valid.all()
    t, ad = _adev(m.rate_estimate_rad_s - RATE, fs, np.array([1.0, 2.0, 4.0]))
    return float(np.mean(ad * np.sqrt(t)))


def test_gauss_markov_allan_variance_is_the_numerical_one() -> None:
    rng = np.random.default_rng(5)
    fs, corr, var = 100.0, 0.5, 2.0
    phi = math.exp(-1 / (fs * corr))
    x = np.empty(400_000)
    x[0] = rng.normal(0, math.sqrt(var))
    w = rng.normal(0, math.sqrt(var * (1 - phi**2)), x.size)
    for i in range(1, x.size):
        x[i] = phi * x[i - 1] + w[i]
    taus = np.array([0.1, 0.5, 1.0, 3.0])
    t, ad = _adev(x, fs, taus)
    assert_allclose(ad**2, gauss_markov_allan_variance(t, corr, var), rtol=0.08)


def test_the_flicker_sum_has_a_flat_floor_over_three_decades() -> None:
    tau = np.logspace(-1, 4, 200)
    adev = np.sqrt(flicker_allan_variance(tau, 1.0))
    assert adev.max() / adev.min() < 1.05  # flat within 5 % from 0.1 s to 1e4 s
    assert FLICKER_TIMES_S[0] == 0.01 and FLICKER_TIMES_S[-1] == 1e5


def test_budget_arw_equals_the_allan_fit_with_every_source_on(matched: OperatingPoint) -> None:
    noise = NoiseSettings()  # readout, Brownian, bias white + flicker + drift, drift
    predicted = budget(matched, noise, rate_rad_s=RATE).arw_rad_s_per_sqrt_hz
    assert_allclose(_arw(matched, noise, 200.0, 7200.0), predicted, rtol=0.10)  # 2 h at 200 Hz


def test_arw_does_not_depend_on_the_sample_rate(matched: OperatingPoint) -> None:
    noise = NoiseSettings()
    slow = _arw(matched, noise, 100.0, 3600.0, seed=2)
    fast = _arw(matched, noise, 1000.0, 1200.0, seed=3)
    assert_allclose(slow, fast, rtol=0.05)


BROWNIAN_ONLY = {
    "white_noise_hz_per_sqrt_hz": 0.0,
    "drift_hz_per_sqrt_s": 0.0,
    "bias_noise_v_per_sqrt_hz": 0.0,
    "bias_flicker_v": 0.0,
    "bias_drift_v_per_sqrt_s": 0.0,
}
# No thermal coefficients: the temperature enters the Brownian formula only.
ATHERMAL = ThermalProperties(youngs_modulus_tc_per_k=0.0, thermal_expansion_per_k=0.0)


@pytest.mark.parametrize("which", ["budget", "simulation"])
def test_brownian_arw_scales_as_q_t_and_amplitude(which: str) -> None:
    """With only Brownian noise: ARW ~ Q^-1/2, T^1/2, amplitude^-1 (fitted exponents +-0.05)."""

    def arw(q: float, t: float, x0: float) -> float:
        op = mode_matched_point(DEVICE, vdc_sense=5.0, quality_factor=q)
        noise = NoiseSettings(**BROWNIAN_ONLY, amplitude_drive_m=x0, amplitude_sense_m=x0)
        temp = TemperatureSettings(temperature_k=t)
        if which == "budget":
            return budget(
                op, noise, thermal=ATHERMAL, temperature=temp, rate_rad_s=RATE
            ).arw_rad_s_per_sqrt_hz
        m = FmGyroSimulator(
            op, noise, sample_rate_hz=100.0, seed=4, thermal=ATHERMAL, temperature=temp
        ).simulate(np.full(120_000, RATE))
        t_, ad = _adev(m.rate_estimate_rad_s - RATE, 100.0, np.array([1.0, 2.0, 4.0]))
        return float(np.mean(ad * np.sqrt(t_)))

    ref = arw(1e4, 300.0, 0.2e-6)
    exponent_q = math.log(arw(4e4, 300.0, 0.2e-6) / ref) / math.log(4.0)
    exponent_t = math.log(arw(1e4, 75.0, 0.2e-6) / ref) / math.log(0.25)
    exponent_x = math.log(arw(1e4, 300.0, 0.05e-6) / ref) / math.log(0.25)
    assert exponent_q == pytest.approx(-0.5, abs=0.05)
    assert exponent_t == pytest.approx(0.5, abs=0.05)
    assert exponent_x == pytest.approx(-1.0, abs=0.05)


def test_flicker_gives_the_budget_bias_instability_and_a_flat_floor(
    mismatched: OperatingPoint,
) -> None:
    """Only the references' 1/f noise: floor / 0.664 = budget's B (25 %), flat over 2 decades."""
    noise = NoiseSettings(
        white_noise_hz_per_sqrt_hz=0.0,
        drift_hz_per_sqrt_s=0.0,
        thermomechanical_noise=False,
        bias_noise_v_per_sqrt_hz=0.0,
        bias_flicker_v=2e-6,
        bias_drift_v_per_sqrt_s=0.0,
    )
    predicted = budget(mismatched, noise, rate_rad_s=RATE).bias_instability_rad_s
    fs = 20.0
    m = FmGyroSimulator(mismatched, noise, sample_rate_hz=fs, seed=6).simulate(
        np.full(int(7200 * fs), RATE)
    )
    taus = np.array([1.0, 3.0, 10.0, 30.0, 100.0, 300.0])
    _, ad = _adev(m.rate_estimate_rad_s - RATE, fs, taus)
    floor = ad / FLICKER_ALLAN_FACTOR
    assert_allclose(np.median(floor), predicted, rtol=0.25)
    assert floor.max() / floor.min() < 1.25 * 1.25  # within 25 % of its median: flat


@pytest.mark.parametrize("point", ["matched", "mismatched"])
def test_rate_error_follows_the_temperature_ramp(
    point: str, matched: OperatingPoint, mismatched: OperatingPoint
) -> None:
    """Compensation off, constant rate: d(error)/dt = temperature coefficient x ramp (5 %).

    At 100 rad/s, where the error is linear in the temperature over the ramp (near matching
    the reopened rest split adds an error quadratic in it, D^2 / 2 W, small there).
    """
    op = matched if point == "matched" else mismatched
    rate = 100.0
    noise = NoiseSettings(enabled=False)
    ramp = 1.0 / 60.0  # K/s, for 60 s
    temp = TemperatureSettings(temperature_rate_k_per_s=ramp)
    coefficient = budget(
        op, NoiseSettings(), rate_rad_s=rate
    ).rate_error_temperature_coefficient_rad_s_per_k
    fs = 10.0
    m = FmGyroSimulator(op, noise, sample_rate_hz=fs, temperature=temp).simulate(
        np.full(int(60 * fs), rate)
    )
    t = np.arange(m.rate_rad_s.size) / fs
    slope = np.polyfit(t, m.rate_estimate_rad_s - rate, 1)[0]
    assert_allclose(slope, coefficient * ramp, rtol=0.05)
    # Compensated, the error is gone (to the first order the compensation uses).
    comp = TemperatureSettings(temperature_rate_k_per_s=ramp, temperature_compensation=True)
    m2 = FmGyroSimulator(op, noise, sample_rate_hz=fs, temperature=comp).simulate(
        np.full(int(60 * fs), rate)
    )
    assert abs(np.polyfit(t, m2.rate_estimate_rad_s - rate, 1)[0]) < 0.01 * abs(slope)


def test_detuning_opens_a_dead_band_near_zero_rate(matched: OperatingPoint) -> None:
    """Near matching, a kelvin reopens a rest split: the estimate at rate W is ~sqrt(W^2 + D^2)."""
    noise = NoiseSettings(enabled=False)
    dead = budget(matched, NoiseSettings(), rate_rad_s=RATE).dead_band_rad_s_per_k
    hot = TemperatureSettings(temperature_k=302.0)
    sim = FmGyroSimulator(matched, noise, sample_rate_hz=10.0, temperature=hot)
    rates = np.array([0.0, 0.5 * 2 * dead, 4 * dead, 40 * dead])
    est = np.abs(sim.simulate(rates).rate_estimate_rad_s)
    expected = np.sqrt(rates**2 + (2 * dead) ** 2)
    assert_allclose(est, expected, rtol=0.05)


def test_mode_match_tracking_holds_the_match_as_the_temperature_moves(
    matched: OperatingPoint,
) -> None:
    noise = NoiseSettings(enabled=False)
    ramp = TemperatureSettings(temperature_rate_k_per_s=0.01)
    tracked = TemperatureSettings(
        temperature_rate_k_per_s=0.01,
        mode_match_tracking=True,
        mode_match_tracking_bandwidth_hz=1.0,
    )
    fs = 20.0
    n = int(300 * fs)
    free = FmGyroSimulator(matched, noise, sample_rate_hz=fs, temperature=ramp).simulate(
        np.zeros(n)
    )
    held = FmGyroSimulator(matched, noise, sample_rate_hz=fs, temperature=tracked).simulate(
        np.zeros(n)
    )
    split_free = free.upper_hz[-1] - free.lower_hz[-1]
    split_held = held.upper_hz[-1] - held.lower_hz[-1]
    assert split_free > 1e-3  # 3 K of ramp reopens the rest split by millihertz
    assert split_held < 0.05 * split_free


CASES = {
    "defaults": ({}, {}),
    "everything": (
        {"bias_reference_shared": True, "bias_flicker_v": 5e-6},
        {
            "temperature_k": 301.0,
            "temperature_rate_k_per_s": 0.05,
            "temperature_compensation": True,
            "mode_match_tracking": True,
            "mode_match_tracking_bandwidth_hz": 2.0,
        },
    ),
    "ideal_but_hot": ({"enabled": False}, {"temperature_rate_k_per_s": 0.1}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_step_and_simulate_agree_bit_for_bit_with_every_source(
    matched: OperatingPoint, case: str
) -> None:
    n_kw, t_kw = CASES[case]
    noise = NoiseSettings(**n_kw)
    temp = TemperatureSettings(**t_kw)
    rates = 3.0 * np.sin(np.arange(2500) / 40.0) + 5.0
    a = FmGyroSimulator(matched, noise, sample_rate_hz=200.0, seed=3, temperature=temp)
    b = FmGyroSimulator(matched, noise, sample_rate_hz=200.0, seed=3, temperature=temp)
    # Blocks of odd sizes across the error stream's 1024-sample blocks, and steps between.
    parts = [a.simulate(rates[:700]), a.simulate(rates[700:1900])]
    steps_a = [a.step(r) for r in rates[1900:]]
    steps_b = [b.step(r) for r in rates]
    for name in FIELDS:
        got = np.concatenate(
            [getattr(p, name) for p in parts] + [[getattr(s, name) for s in steps_a]]
        )
        assert_array_equal(got, [getattr(s, name) for s in steps_b], err_msg=name)


def test_amplitude_within_a_third_of_the_gap_is_refused(matched: OperatingPoint) -> None:
    with pytest.raises(ParameterError, match=r"amplitude_drive_m=.*third of the"):
        build_error_model(matched, NoiseSettings(amplitude_drive_m=0.7e-6))
    # Not with the Brownian noise off: the amplitude is then not used.
    build_error_model(
        matched, NoiseSettings(amplitude_drive_m=0.7e-6, thermomechanical_noise=False)
    )


def test_budget_reports_the_amplitude_softening(matched: OperatingPoint) -> None:
    from cberb_ros.model.averaging import amplitude_frequency_shift_hz, amplitude_rate_error_rad_s

    b = budget(matched, NoiseSettings(), rate_rad_s=RATE).as_dict()
    assert b["amplitude_frequency_shift_hz"]["drive"] == amplitude_frequency_shift_hz(
        matched, "drive", 0.2e-6
    )
    assert (
        b["amplitude_frequency_shift_hz"]["drive"] < b["amplitude_frequency_shift_hz"]["sense"] < 0
    )
    # Per metre of amplitude error, linear: a nanometre gives a thousandth of a micrometre's.
    per_m = b["amplitude_rate_error_rad_s_per_m"]["drive"]
    assert_allclose(
        amplitude_rate_error_rad_s(matched, RATE, "drive", 0.2e-6, 1e-9), per_m * 1e-9, rtol=1e-12
    )
