"""Measurement model: ideal round trip, noise statistics, determinism, long records, clamping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.signal import lfilter

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    ParameterError,
    coupled_frequencies,
    instability_region,
    mode_matched_point,
    rate_noise_gain_rad_s_per_hz,
    split_slope_hz_per_rad_s,
)
from cberb_ros.sensor import IDEAL, FmGyroSimulator, NoiseSettings, RateEstimator, max_rate_rad_s
from cberb_ros.sensor.estimation import split_std_hz

FIELDS = ("rate_rad_s", "lower_hz", "upper_hz", "whirl", "rate_estimate_rad_s", "valid", "clamped")


@pytest.fixture(scope="module")
def matched() -> OperatingPoint:
    return mode_matched_point(DeviceParameters(), vdc_sense=5.0)


@pytest.fixture(scope="module")
def mismatched() -> OperatingPoint:
    return OperatingPoint(DeviceParameters(), 0.0, 0.0)


def test_ideal_round_trip_matched(matched: OperatingPoint) -> None:
    sim = FmGyroSimulator(matched, IDEAL, sample_rate_hz=200.0)
    for rate in (2.0, -2.0, 0.01, 35.0):
        s = sim.step(rate)
        assert s.valid
        assert_allclose(s.rate_estimate_rad_s, rate, rtol=1e-9)
    s = sim.step(2.0)
    # Independent path: the core's sweep at the same rate.
    sweep = coupled_frequencies(matched, 2.0)
    assert s.lower_hz == float(sweep.lower_hz) and s.upper_hz == float(sweep.upper_hz)
    assert (s.upper_hz - s.lower_hz) / 2.0 == pytest.approx(0.313, abs=1e-3)
    assert sim.step(-2.0).whirl == -1 and sim.step(2.0).whirl == 1
    assert sim.step(0.0).whirl == 0  # at rest the ideal sensor cannot tell the whirl


def test_ideal_mismatched_rest_reads_zero(mismatched: OperatingPoint) -> None:
    # The model's own rest pair of a mismatched point sits within a few ulp of the zero-rate
    # split, on either side by the kernel: within the pair's round-off it reads rate 0.
    s = FmGyroSimulator(mismatched, IDEAL).step(0.0)
    assert s.valid and s.rate_estimate_rad_s == 0.0
    m = FmGyroSimulator(mismatched, IDEAL).simulate([1e-3, 2.0, -2.0])
    assert_allclose(m.rate_estimate_rad_s, [1e-3, 2.0, -2.0], rtol=1e-2)


def test_noise_std_matches_prediction(matched: OperatingPoint) -> None:
    noise = NoiseSettings(white_noise_hz_per_sqrt_hz=1e-3, tracker_bandwidth_hz=50.0)
    sim = FmGyroSimulator(matched, noise, sample_rate_hz=200.0, seed=7)
    m = sim.simulate(np.full(200 * 10, 2.0))  # 10 s at 200 Hz, as the node would see it
    assert m.valid.all()
    std = float(np.std(m.rate_estimate_rad_s))
    predicted = math.sqrt(m.rate_variance[0])
    # Independent prediction: sqrt(2) sigma_f through the local sensitivity, with each
    # tracker's per-sample spread at 200 Hz: density^2 fs / 2 (1 - phi) / (1 + phi).
    phi = math.exp(-2 * math.pi * 50.0 / 200.0)
    sigma_f = 1e-3 * math.sqrt(0.5 * 200.0 * (1 - phi) / (1 + phi))
    by_slope = math.sqrt(2.0) * sigma_f / float(split_slope_hz_per_rad_s(matched, 2.0))
    by_gain = math.sqrt(2.0) * sigma_f * float(rate_noise_gain_rad_s_per_hz(matched, 2.0))
    assert_allclose(predicted, by_slope, rtol=1e-6)
    assert_allclose(predicted, by_gain, rtol=1e-6)
    assert_allclose(std, predicted, rtol=0.1)
    assert_allclose(float(np.mean(m.rate_estimate_rad_s)), 2.0, atol=4 * predicted / math.sqrt(50))


def test_split_density_independent_of_sample_rate(matched: OperatingPoint) -> None:
    """The split's low-frequency density (hence the ARW) is the tracker's, at any rate.

    Sampling changes only the per-sample spread: d^2 fs / 2 (1 - phi) / (1 + phi), which
    tends to d^2 pi B / 2 for fs >> B (a per-sample Gaussian would keep the spread and
    change the density instead).
    """
    noise = NoiseSettings(
        white_noise_hz_per_sqrt_hz=1e-3, drift_hz_per_sqrt_s=0.0, thermomechanical_noise=False
    )
    densities = []
    for fs in (100.0, 1000.0):
        m = FmGyroSimulator(matched, noise, sample_rate_hz=fs, seed=1).simulate(
            np.full(int(300 * fs), 2.0)
        )
        split = m.upper_hz - m.lower_hz
        assert_allclose(np.std(split), split_std_hz(matched, noise, sample_rate_hz=fs), rtol=0.05)
        # Mean over 1 s blocks: variance S / (2 tau) for one-sided density S at tau >> 1/B.
        blocks = split[: int(300 * fs)].reshape(300, int(fs)).mean(axis=1)
        densities.append(math.sqrt(2.0 * np.var(blocks) * 1.0))
    assert_allclose(densities, math.sqrt(2.0) * 1e-3, rtol=0.12)
    assert_allclose(densities[0], densities[1], rtol=0.12)


def test_step_and_simulate_agree_bit_for_bit(matched: OperatingPoint) -> None:
    rates = 3.0 * np.sin(np.arange(3000) / 50.0)
    a = FmGyroSimulator(matched, NoiseSettings(), sample_rate_hz=200.0, seed=3)
    b = FmGyroSimulator(matched, NoiseSettings(), sample_rate_hz=200.0, seed=3)
    block = a.simulate(rates)
    steps = [b.step(r) for r in rates]
    for name in FIELDS:
        assert_array_equal(getattr(block, name), [getattr(s, name) for s in steps], err_msg=name)
    assert_allclose(block.rate_variance, [s.rate_variance for s in steps], rtol=2e-3)


@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("ramp", [False, True])
def test_step_and_simulate_agree_bit_for_bit_under_acceleration(
    matched: OperatingPoint, noisy: bool, ramp: bool
) -> None:
    """Per-sample accelerations (and a temperature ramp, the other perturbed path): the
    vectorised and the scalar paths give the same numbers bit for bit, in any split."""
    from cberb_ros.sensor.temperature import TemperatureSettings

    rng = np.random.default_rng(5)
    rates = np.repeat(rng.uniform(-5.0, 5.0, 300), 10)
    acc = rng.normal(0.0, 20.0, (rates.size, 3)) + np.array([0.0, 0.0, 9.81])
    noise = NoiseSettings(enabled=noisy)
    temp = TemperatureSettings(temperature_rate_k_per_s=0.01 if ramp else 0.0)

    def sim() -> FmGyroSimulator:
        return FmGyroSimulator(matched, noise, seed=3, temperature=temp, sensitive_axis="y")

    block = sim().simulate(rates, acc)
    b = sim()
    steps = [b.step(r, tuple(x)) for r, x in zip(rates, acc, strict=True)]
    c = sim()
    parts = [c.simulate(rates[:777], acc[:777]), c.step(rates[777], tuple(acc[777]))]
    rest = c.simulate(rates[778:], acc[778:])
    for name in FIELDS:
        want = getattr(block, name)
        assert_array_equal(want, [getattr(s, name) for s in steps], err_msg=name)
        split = np.concatenate([getattr(parts[0], name), [getattr(parts[1], name)]])
        assert_array_equal(want, np.concatenate([split, getattr(rest, name)]), err_msg=name)
    plain = sim().simulate(rates)
    assert np.max(np.abs(block.rate_estimate_rad_s - plain.rate_estimate_rad_s)) > 0.1


def test_simulate_is_deterministic_and_chunkable(matched: OperatingPoint) -> None:
    rates = np.linspace(-5.0, 5.0, 5000)
    one = FmGyroSimulator(matched, NoiseSettings(), seed=11).simulate(rates)
    again = FmGyroSimulator(matched, NoiseSettings(), seed=11).simulate(rates)
    sim = FmGyroSimulator(matched, NoiseSettings(), seed=11)
    parts = [sim.simulate(rates[:1234]), sim.simulate(rates[1234:1235]), sim.simulate(rates[1235:])]
    other = FmGyroSimulator(matched, NoiseSettings(), seed=12).simulate(rates)
    for name in FIELDS:
        assert_array_equal(getattr(one, name), getattr(again, name))
        assert_array_equal(getattr(one, name), np.concatenate([getattr(p, name) for p in parts]))
    assert not np.array_equal(one.lower_hz, other.lower_hz)


def test_simulate_long_sine(matched: OperatingPoint) -> None:
    """400 000 samples in one call are the sensor: the rate, lagged by the tracker, plus noise.

    bench/bench_physics.py times this call (target: 200 000 samples/s).
    """
    noise = NoiseSettings()
    sim = FmGyroSimulator(matched, noise, sample_rate_hz=1000.0, seed=0)
    rates = 2.0 * np.sin(np.arange(400_000) / 1000.0)
    m = sim.simulate(rates)
    assert len(m) == rates.size
    assert_array_equal(m.rate_rad_s, rates)
    assert m.valid.all() and not m.clamped.any()
    assert (m.upper_hz >= m.lower_hz).all()
    # Mode-matched, the split (and so the estimate) is linear in the rate: the trackers' lag
    # is the first-order filter of the rate itself.
    phi = noise.pole(1000.0)
    lagged = lfilter([1.0 - phi], [1.0, -phi], rates, zi=[phi * rates[0]])[0]
    residual = m.rate_estimate_rad_s - lagged
    std = np.sqrt(m.rate_variance)
    assert_allclose(std, std[0], rtol=1e-6)
    assert abs(float(residual.mean())) < 1e-4
    assert_allclose(residual.std(), std[0], rtol=0.02)
    assert np.abs(residual).max() < 8 * std[0]


def test_whirl_flips_with_noise_at_rest(matched: OperatingPoint) -> None:
    m = FmGyroSimulator(matched, NoiseSettings(), seed=5).simulate(np.zeros(20000))
    assert set(np.unique(m.whirl)) == {-1, 1}
    assert (m.upper_hz >= m.lower_hz).all()
    std = math.sqrt(m.rate_variance[0])
    # Unbiased at rest: the order of the trackers decides the sign.
    assert abs(float(np.mean(m.rate_estimate_rad_s))) < 4 * std / math.sqrt(100)
    assert_allclose(np.std(m.rate_estimate_rad_s), std, rtol=0.1)


def test_mismatched_has_near_zero_sensitivity(mismatched: OperatingPoint) -> None:
    est = RateEstimator(mismatched, NoiseSettings())
    assert float(split_slope_hz_per_rad_s(mismatched, 0.1)) < 1e-4
    # The same frequency noise costs orders of magnitude more rate noise than when matched.
    matched_var = RateEstimator(mode_matched_point(vdc_sense=5.0), NoiseSettings()).rate_variance(
        0.1
    )
    assert float(est.rate_variance(0.1)[0]) > 1e4 * float(matched_var[0])
    m = FmGyroSimulator(mismatched, NoiseSettings(), seed=2).simulate(np.zeros(5000))
    assert m.valid.mean() > 0.99
    assert np.isfinite(m.rate_variance).all() and np.isfinite(m.rate_estimate_rad_s).all()


def test_tracker_lag_time_constant(matched: OperatingPoint) -> None:
    noise = NoiseSettings(
        white_noise_hz_per_sqrt_hz=0.0, drift_hz_per_sqrt_s=0.0, tracker_bandwidth_hz=10.0
    )
    sim = FmGyroSimulator(matched, noise, sample_rate_hz=1000.0)
    sim.simulate(np.zeros(10))
    m = sim.simulate(np.full(1000, 2.0))
    tau = 1.0 / (2 * math.pi * 10.0)
    k = round(tau * 1000.0)  # one time constant after the step: 1 - 1/e of the way
    split = m.upper_hz - m.lower_hz
    assert_allclose(split[k - 1] / split[-1], 1 - math.exp(-1), atol=0.02)
    assert_allclose(m.rate_estimate_rad_s[-1], 2.0, rtol=1e-6)


def test_retune_keeps_stream_and_relocks(matched: OperatingPoint) -> None:
    sim = FmGyroSimulator(matched, NoiseSettings(), seed=4)
    sim.simulate(np.full(100, 2.0))
    other = mode_matched_point(vdc_sense=8.0)
    sim.retune(op=other, sample_rate_hz=400.0)
    s = sim.step(2.0)
    assert s.valid and abs(s.rate_estimate_rad_s - 2.0) < 0.05
    assert sim.sample_rate_hz == 400.0 and sim.op is other


def test_commands_beyond_stable_range_are_clamped(matched: OperatingPoint) -> None:
    onset = instability_region(matched)[0][0]
    limit = max_rate_rad_s(matched)
    assert 0.98 * onset < limit < onset
    sim = FmGyroSimulator(matched, NoiseSettings(), seed=0)
    m = sim.simulate([1e5, -2e5, 2.0])
    assert_array_equal(m.clamped, [True, True, False])
    assert_allclose(m.rate_rad_s[:2], [limit, -limit])
    assert np.isfinite(m.lower_hz).all() and np.isfinite(m.rate_estimate_rad_s).all()
    assert m.valid[:2].all() and m.rate_estimate_rad_s[0] == pytest.approx(limit, rel=1e-3)
    s = sim.step(9.5e4)
    assert s.clamped and math.isfinite(s.rate_estimate_rad_s)


def test_non_finite_rate_is_an_error(matched: OperatingPoint) -> None:
    with pytest.raises(ParameterError, match="not finite"):
        FmGyroSimulator(matched).simulate([1.0, math.nan])
    with pytest.raises(ParameterError, match="inf"):
        FmGyroSimulator(matched).step(math.inf)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"white_noise_hz_per_sqrt_hz": -1.0}, "white_noise_hz_per_sqrt_hz=-1"),
        ({"drift_hz_per_sqrt_s": math.nan}, "drift_hz_per_sqrt_s"),
        ({"tracker_bandwidth_hz": 0.0}, "tracker_bandwidth_hz=0"),
        ({"enabled": 1}, "enabled=1"),
    ],
)
def test_noise_settings_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        NoiseSettings(**kwargs)  # type: ignore[arg-type]


def test_noise_settings_numbers() -> None:
    n = NoiseSettings(white_noise_hz_per_sqrt_hz=2e-3, tracker_bandwidth_hz=8.0)
    assert n.frequency_std_hz == pytest.approx(2e-3 * math.sqrt(math.pi * 4.0))
    assert n.split_std_hz == pytest.approx(math.sqrt(2) * n.frequency_std_hz)
    assert IDEAL.split_std_hz == 0.0


def test_bad_seed_is_an_error(matched: OperatingPoint) -> None:
    with pytest.raises(ParameterError, match="seed"):
        FmGyroSimulator(matched, seed=-1)


@pytest.mark.parametrize(("vdc_drive", "vdc_sense"), [(0.0, 0.0), (10.0, 5.0)])
def test_common_drift_at_rest_never_invalidates_a_sample(
    vdc_drive: float, vdc_sense: float
) -> None:
    """A drift common to both modes lowers the mean, and with it (f2 - f1)(f2 + f1), below
    the rest value while f2 - f1 stays above: the floor reads it as rest, not as no rate."""
    op = OperatingPoint(DeviceParameters(), vdc_drive, vdc_sense, quality_factor=1e4)
    m = FmGyroSimulator(op, NoiseSettings(), sample_rate_hz=200.0, seed=1).simulate(
        np.zeros(100_000)
    )
    assert m.valid.all()


def test_scalar_variance_is_the_vectorised_one_bit_for_bit(
    matched: OperatingPoint, mismatched: OperatingPoint
) -> None:
    rng = np.random.default_rng(8)
    for op in (matched, mismatched):
        est = RateEstimator(op, NoiseSettings(), sample_rate_hz=1000.0)
        rates = np.concatenate([rng.uniform(-40, 40, 300), [0.0, 1e-3, -1e-3]])
        sweep = coupled_frequencies(op, rates)
        lo = sweep.lower_hz + rng.normal(0, 1e-3, rates.size)
        hi = sweep.upper_hz + rng.normal(0, 1e-3, rates.size)
        vec = est.variance_from_pair(lo, hi)
        assert [est.variance_scalar(a, b) for a, b in zip(lo, hi, strict=True)] == list(vec)
