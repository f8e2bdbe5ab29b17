"""The scalar inversion (the nodes' hot path) is the vectorised one, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    coupled_frequencies,
    invert_rate_scalar,
    invert_rate_unchecked,
    mode_matched_point,
    whirl_sign,
)
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.noise import NoiseSettings

POINTS = {
    "matched": mode_matched_point(DeviceParameters(), vdc_sense=5.0),
    "mismatched": OperatingPoint(DeviceParameters(), 0.0, 0.0),
    "biased": OperatingPoint(DeviceParameters(), 10.0, 5.0),
}


def _pairs(op: OperatingPoint, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    omega = np.concatenate([rng.uniform(-50, 50, 3000), rng.uniform(-3e4, 3e4, 1000), [0.0]])
    sw = coupled_frequencies(op, omega)
    jitter = rng.normal(0.0, 1e-3, (2, omega.size)) * rng.integers(0, 2, (2, omega.size))
    lo = np.concatenate([sw.lower_hz, sw.lower_hz + jitter[0], [np.nan, 1.0, 0.0, -5.0]])
    hi = np.concatenate([sw.upper_hz, sw.upper_hz + jitter[1], [1.0, 2.0, 1e308, np.inf]])
    whirl = np.concatenate([whirl_sign(op, omega), -whirl_sign(op, omega), [1, -1, 0, 1]])
    return lo, hi, whirl


@pytest.mark.parametrize("name", sorted(POINTS))
def test_scalar_equals_vector_bit_for_bit(name: str) -> None:
    op = POINTS[name]
    lo, hi, whirl = _pairs(op, np.random.default_rng(3))
    with np.errstate(all="ignore"):
        rate_v, valid_v = invert_rate_unchecked(op, lo, hi, whirl)
    scalar = [invert_rate_scalar(op, a, b, w) for a, b, w in zip(lo, hi, whirl, strict=True)]
    rate_s = np.array([r for r, _ in scalar])
    valid_s = np.array([v for _, v in scalar])
    np.testing.assert_array_equal(valid_s, valid_v)
    assert rate_s.tobytes() == rate_v.tobytes()
    assert valid_v.sum() > 3000, "the comparison covers valid pairs, not only refusals"


@pytest.mark.parametrize("name", sorted(POINTS))
def test_estimator_scalar_equals_vector(name: str) -> None:
    op = POINTS[name]
    est = RateEstimator(op, NoiseSettings(white_noise_hz_per_sqrt_hz=1e-3))
    lo, hi, whirl = _pairs(op, np.random.default_rng(4))
    with np.errstate(all="ignore"):
        rate_v, valid_v = est.estimate(lo, hi, whirl)
    scalar = [est.estimate_scalar(a, b, w) for a, b, w in zip(lo, hi, whirl, strict=True)]
    assert np.array([r for r, _ in scalar]).tobytes() == rate_v.tobytes()
    np.testing.assert_array_equal([v for _, v in scalar], valid_v)
