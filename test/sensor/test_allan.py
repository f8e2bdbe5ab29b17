"""The overlapping Allan deviation against allantools, the IEEE 952 fit on noises of known terms.

White rate noise of density N gives sigma(tau) = N / sqrt(tau); a rate random walk K gives
K sqrt(tau / 3); a 1/f rate noise of bias instability B a floor at 0.664 B. Each is
synthesised here with its known term, and the fit must read it back (within the scatter
of a 2^18 to 2^20 sample record) and report no term the noise does not have.
"""

from __future__ import annotations

import math

import allantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cberb_ros.sensor.allan import (
    BIAS_INSTABILITY_FACTOR,
    AllanAccumulator,
    fit_ieee952,
    overlapping_adev,
)
from cberb_ros.sensor.grades import (
    GRADES,
    arw_deg_per_sqrt_h,
    arw_rad_s_per_sqrt_hz,
    bias_deg_per_h,
    bias_rad_s,
    grade,
    grade_of_arw,
    grade_of_bias_instability,
)

FS = 100.0


def white(rng: np.random.Generator, n: int, density: float) -> np.ndarray:
    """White rate noise of IEEE 952 density N (rad/s/sqrt(Hz)): sample std N sqrt(fs)."""
    return rng.normal(size=n) * density * math.sqrt(FS)


def random_walk(rng: np.random.Generator, n: int, k: float) -> np.ndarray:
    """Rate random walk K (rad/s/sqrt(s)): increments of std K sqrt(dt)."""
    return np.cumsum(rng.normal(size=n)) * k / math.sqrt(FS)


def flicker(rng: np.random.Generator, n: int, b: float) -> np.ndarray:
    """1/f rate noise of bias instability B: one-sided PSD B^2 / (pi f).

    Shaped in a record 8 times longer, of which the first n samples are kept, so the
    record holds the power below 1 / (its length) that a real 1/f noise has.
    """
    m = 8 * n
    w = np.fft.rfft(rng.normal(size=m))
    f = np.fft.rfftfreq(m, 1.0 / FS)
    shape = np.zeros_like(f)
    # A unit white sample sequence has one-sided PSD 2 / fs.
    shape[1:] = np.sqrt(b * b / (math.pi * f[1:]) * FS / 2.0)
    return np.fft.irfft(w * shape, m)[:n]


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 5000), seed=st.integers(0, 2**31), offset=st.floats(-1e3, 1e3))
def test_overlapping_adev_equals_allantools(n: int, seed: int, offset: float) -> None:
    y = np.random.default_rng(seed).normal(size=n) * 0.01 + offset
    curve = overlapping_adev(y, 250.0)
    taus, adev, _err, count = allantools.oadev(y, rate=250.0, data_type="freq", taus="octave")
    np.testing.assert_array_equal(curve.tau_s, taus)
    np.testing.assert_array_equal(curve.count, count)
    np.testing.assert_allclose(curve.adev, adev, rtol=1e-9, atol=1e-300)


def test_accumulator_equals_one_call_and_skips_non_finite() -> None:
    rng = np.random.default_rng(3)
    y = rng.normal(size=10_000)
    y[[5, 77, 900]] = np.nan
    acc = AllanAccumulator(100)  # grows past its first guess
    for part in np.array_split(y, 13):
        acc.add(part)
    assert len(acc) == 9997
    streamed = acc.curve(FS)
    assert streamed is not None
    whole = overlapping_adev(y, FS)
    np.testing.assert_allclose(streamed.adev, whole.adev, rtol=1e-12)
    assert AllanAccumulator().curve(FS) is None  # nothing collected


def test_white_noise_gives_n_and_nothing_else() -> None:
    spurious = 0
    for seed in range(12):
        fit = fit_ieee952(overlapping_adev(white(np.random.default_rng(seed), 2**18, 1e-3), FS))
        assert fit.arw_rad_s_per_sqrt_hz == pytest.approx(1e-3, rel=0.06), seed
        assert fit.rate_random_walk_rad_s_per_sqrt_s is None, seed
        spurious += fit.bias_instability_rad_s is not None
    # The tail of a finite record scatters; now and then it looks like a floor.
    assert spurious <= 2


def test_rate_random_walk_gives_k() -> None:
    for seed in range(4):
        rng = np.random.default_rng(seed)
        # Crossing at sqrt(3) N / K = 17 s: the +1/2 slope shows well inside the record.
        y = white(rng, 2**20, 1e-3) + random_walk(rng, 2**20, 1e-4)
        fit = fit_ieee952(overlapping_adev(y, FS))
        assert fit.arw_rad_s_per_sqrt_hz == pytest.approx(1e-3, rel=0.06), seed
        # A random walk's long-tau points scatter by tens of percent between records.
        assert fit.rate_random_walk_rad_s_per_sqrt_s == pytest.approx(1e-4, rel=0.25), seed
        assert fit.rrw_tau_s is not None and fit.rrw_tau_s[0] > 30


def test_flicker_floor_gives_b() -> None:
    for seed in range(4):
        rng = np.random.default_rng(seed)
        fit = fit_ieee952(overlapping_adev(flicker(rng, 2**19, 1e-3), FS))
        # The floor is the lowest point: a little below 0.664 B in a scattered record.
        assert fit.bias_instability_rad_s == pytest.approx(1e-3, rel=0.2), seed
        assert fit.arw_rad_s_per_sqrt_hz is None and fit.rate_random_walk_rad_s_per_sqrt_s is None
    # White noise on a floor: both, the floor where the -1/2 line meets it.
    rng = np.random.default_rng(9)
    y = white(rng, 2**19, 1e-3) + flicker(rng, 2**19, 2e-4)
    fit = fit_ieee952(overlapping_adev(y, FS))
    assert fit.arw_rad_s_per_sqrt_hz == pytest.approx(1e-3, rel=0.1)
    assert fit.bias_instability_rad_s == pytest.approx(2e-4, rel=0.2)
    assert pytest.approx(0.664, abs=5e-4) == BIAS_INSTABILITY_FACTOR


def test_too_little_data() -> None:
    fit = fit_ieee952(overlapping_adev(np.arange(20.0), FS))
    assert fit.grade is None and fit.arw_rad_s_per_sqrt_hz is None
    with pytest.raises(ValueError, match="at least 3"):
        overlapping_adev([1.0, np.nan, 2.0], FS)
    with pytest.raises(ValueError, match="rate_hz"):
        overlapping_adev(np.ones(10), 0.0)


def test_units() -> None:
    # 1 deg/sqrt(h) = pi/180 rad / sqrt(3600 s) = 2.909e-4 rad/s/sqrt(Hz).
    assert arw_rad_s_per_sqrt_hz(1.0) == pytest.approx(math.pi / 180 / 60)
    assert arw_deg_per_sqrt_h(arw_rad_s_per_sqrt_hz(0.37)) == pytest.approx(0.37)
    # 1 deg/h = 4.848e-6 rad/s.
    assert bias_rad_s(1.0) == pytest.approx(math.pi / 180 / 3600)
    assert bias_deg_per_h(bias_rad_s(12.5)) == pytest.approx(12.5)


@pytest.mark.parametrize(
    ("arw", "bias", "expected"),
    [
        (1.0, 100.0, "rate"),
        (0.5, 10.0, "tactical"),  # the table's bounds belong to the better grade
        (0.1, 1.0, "tactical"),
        (0.01, 0.05, "tactical"),  # between the table's ranges: tactical, not navigation
        (0.0005, 0.005, "navigation"),
        (0.001, 0.005, "tactical"),  # navigation needs < 0.001 deg/sqrt(h)
        (0.0005, 50.0, "rate"),  # the worse of the two
        (2.0, 0.001, "rate"),
        (0.1, 5000.0, "rate"),  # beyond the rate range: still the lowest grade
        (None, 0.005, "navigation"),
        (0.2, None, "tactical"),
    ],
)
def test_grade(arw: float | None, bias: float | None, expected: str) -> None:
    assert grade(arw, bias) == expected


def test_grade_table_and_refusals() -> None:
    assert set(GRADES) == {"rate", "tactical", "navigation"}
    assert GRADES["tactical"]["arw_deg_per_sqrt_h"] == (0.05, 0.5)
    assert grade_of_arw(0.6) == "rate" and grade_of_bias_instability(0.009) == "navigation"
    with pytest.raises(ValueError, match="needs"):
        grade(None, None)
    with pytest.raises(ValueError, match="finite"):
        grade(float("nan"), 1.0)
    with pytest.raises(ValueError, match=">= 0"):
        grade(-1.0, None)
