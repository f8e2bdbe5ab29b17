"""Rate from the two measured modal frequencies: the one inversion both nodes use.

A thin layer over ``invert_rate_unchecked`` that adds what a measurement needs: pairs whose
split lies below the zero-rate split by no more than the split noise are read as rate 0
(the core refuses them: no rate produces them, but noise does), and the variance of the
estimate at a rate, propagated from the split noise through the inversion itself.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.gyroscopic import (
    coupled_frequencies,
    frequencies_from_coefficients,
    frequency_pair_scalar,
)
from ..model.inversion import invert_rate_scalar, invert_rate_unchecked
from ..model.reduced import OperatingPoint, ReducedPoint
from ..model.sensitivity import coefficients_at, stiffness_temperature_derivative
from ..model.thermal import SILICON, ThermalProperties
from .errors import tracker_densities
from .noise import NoiseSettings

__all__ = [
    "FLOOR_SIGMAS",
    "split_std_hz",
    "VARIANCE_REFRESH_REL",
    "RateEstimator",
    "VARIANCE_FLOOR_RAD2_S2",
    "VarianceCache",
]

# A split this many standard deviations below the zero-rate split still reads as rate 0.
FLOOR_SIGMAS = 6.0
# Relative round-off allowance on the zero-rate split (the ideal sensor at a mismatched
# point lands a few ulps below it).
_FLOOR_REL = 1e-9
# Mean frequency must agree with the rest mean as closely as the core's sum relation demands
# (1e-3 on the sum of squares is 5e-4 on the mean frequency).
_MEAN_REL = 5e-4
# Smallest variance published: REP 145 reads a zero covariance as "unknown", and a filter
# must never be handed an infinitely certain measurement.
VARIANCE_FLOOR_RAD2_S2 = 1e-12
# The per-sample paths recompute the variance after this relative change of |rate|.
VARIANCE_REFRESH_REL = 1e-3


def split_std_hz(
    op: OperatingPoint,
    noise: NoiseSettings,
    temperature_k: float = 300.0,
    sample_rate_hz: float | None = None,
) -> float:
    """Standard deviation of the measured split (two independent trackers), Hz.

    Each tracker's white density d (readout and Brownian, ``errors.tracker_densities``)
    through its first-order low-pass: variance d^2 pi B / 2 in continuous time (noise
    bandwidth pi B / 2), or, sampled at ``sample_rate_hz`` as the simulator does (the
    density kept, see ``FmGyroSimulator``), d^2 fs / 2 (1 - phi) / (1 + phi) with
    phi = exp(-2 pi B / fs); the two agree for fs >> B. 0 for the ideal sensor.
    """
    if not noise.enabled:
        return 0.0
    lo, hi = tracker_densities(op, noise, temperature_k)
    if sample_rate_hz is None:
        band = 0.5 * math.pi * noise.tracker_bandwidth_hz
    else:
        phi = noise.pole(sample_rate_hz)
        band = 0.5 * sample_rate_hz * (1.0 - phi) / (1.0 + phi)
    if lo == hi:
        return math.sqrt(2.0) * lo * math.sqrt(band)
    return math.hypot(lo, hi) * math.sqrt(band)


def _floored(
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    rate: NDArray[np.float64],
    valid: NDArray[np.bool_],
    zero_split_hz: Any,
    zero_mean_hz: Any,
    tol_hz: Any,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Invalid pairs at most ``tol_hz`` below the zero-rate split (and at its mean) read 0."""
    with np.errstate(invalid="ignore"):
        mean = 0.5 * (lo + hi)
        # The split the inversion sees, (f2 - f1)(f2 + f1) / (2 f_mean0): a drift common to
        # both modes moves the mean, and with it this product, below the rest value while
        # the bare difference stays above it.
        split = (hi - lo) * (hi + lo) / (2.0 * np.asarray(zero_mean_hz))
        floor = (
            ~valid
            & (lo > 0)
            & (split <= zero_split_hz)
            & (split >= np.subtract(zero_split_hz, tol_hz))
            & (np.abs(mean - zero_mean_hz) <= np.multiply(_MEAN_REL, zero_mean_hz))
        )
    return np.asarray(np.where(floor, 0.0, rate)), np.asarray(valid | floor)


def _at_floor(
    lo: float, hi: float, zero_split_hz: float, zero_mean_hz: float, tol_hz: float
) -> bool:
    """``_floored``'s test for one pair in plain floats (the same operations)."""
    mean = 0.5 * (lo + hi)
    split = (hi - lo) * (hi + lo) / (2.0 * zero_mean_hz)
    return (
        lo > 0
        and split <= zero_split_hz
        and split >= zero_split_hz - tol_hz
        and abs(mean - zero_mean_hz) <= _MEAN_REL * zero_mean_hz
    )


class RateEstimator:
    """Inverts measured frequency pairs at one operating point; precomputes the rest split.

    With ``compensation`` the ``*_at`` methods invert with the device's stiffnesses at a
    sensed temperature (first order in it, ``model.sensitivity``) instead of the reference.

    Args:
        op: the operating point the frequencies were measured at.
        noise: the trackers' noise, for the zero-rate floor and the variance.
        temperature_k: temperature of the Brownian noise in the variance, K.
        thermal: the material's temperature coefficients (for compensation).
        compensation: invert at the sensed temperature.
        sample_rate_hz: the pairs' sample rate, for the variance (None: fs >> B).
    """

    def __init__(
        self,
        op: OperatingPoint,
        noise: NoiseSettings,
        *,
        temperature_k: float = 300.0,
        thermal: ThermalProperties = SILICON,
        compensation: bool = False,
        sample_rate_hz: float | None = None,
    ) -> None:
        self.op = op
        self.noise = noise
        zero = coupled_frequencies(op, 0.0)
        self.zero_rate_split_hz = float(zero.split_hz)
        self.zero_rate_mean_hz = float(0.5 * (zero.lower_hz + zero.upper_hz))
        # The zero-rate floor uses the continuous-time spread (as rate_estimator, which does
        # not know the sample rate, does); the variance the spread at the sample rate.
        self.split_std_hz = split_std_hz(op, noise, temperature_k)
        self._variance_std_hz = split_std_hz(op, noise, temperature_k, sample_rate_hz)
        self._floor_tol_hz = FLOOR_SIGMAS * self.split_std_hz + _FLOOR_REL * self.zero_rate_mean_hz
        self.thermal = thermal
        self.compensation = compensation
        if compensation:
            self._dk_dt = (
                stiffness_temperature_derivative(op, "sense", thermal),
                stiffness_temperature_derivative(op, "drive", thermal),
            )

    def estimate(
        self, lower_hz: ArrayLike, upper_hz: ArrayLike, whirl: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Signed rate (rad/s) and validity of each pair; invalid pairs carry rate 0."""
        lo = np.asarray(lower_hz, dtype=float)
        hi = np.asarray(upper_hz, dtype=float)
        rate, valid = invert_rate_unchecked(self.op, lo, hi, whirl)
        if np.all(valid):
            return rate, valid
        return _floored(
            lo, hi, rate, valid, self.zero_rate_split_hz, self.zero_rate_mean_hz, self._floor_tol_hz
        )

    def estimate_scalar(self, lower_hz: float, upper_hz: float, whirl: float) -> tuple[float, bool]:
        """``estimate`` for one pair in plain floats, bit for bit the same (the hot path)."""
        rate, valid = invert_rate_scalar(self.op, lower_hz, upper_hz, whirl)
        if valid:
            return rate, True
        floor = _at_floor(
            float(lower_hz),
            float(upper_hz),
            self.zero_rate_split_hz,
            self.zero_rate_mean_hz,
            self._floor_tol_hz,
        )
        return (0.0, True) if floor else (rate, False)

    # Temperature compensation ---------------------------------------------------------------
    def _compensated(self, temperature_k: ArrayLike) -> ReducedPoint:
        dt = np.asarray(temperature_k, dtype=float) - self.thermal.reference_temperature_k
        c = self.op.coefficients
        kp = c.k_p + self._dk_dt[0] * dt
        kq = c.k_q + self._dk_dt[1] * dt
        return ReducedPoint(coefficients_at(self.op, k_p=kp, k_q=kq), self.op.time_ref_s)  # type: ignore[arg-type]

    def estimate_at(
        self, lower_hz: ArrayLike, upper_hz: ArrayLike, whirl: ArrayLike, temperature_k: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """``estimate`` with compensation at the sensed temperatures (one per pair)."""
        if not self.compensation:
            return self.estimate(lower_hz, upper_hz, whirl)
        point = self._compensated(temperature_k)
        lo = np.asarray(lower_hz, dtype=float)
        hi = np.asarray(upper_hz, dtype=float)
        rate, valid = invert_rate_unchecked(point, lo, hi, whirl)  # type: ignore[arg-type]
        if np.all(valid):
            return rate, valid
        zero = frequencies_from_coefficients(
            point.coefficients, point.time_ref_s, np.zeros_like(lo)
        )
        zmean = 0.5 * (zero.lower_hz + zero.upper_hz)
        tol = FLOOR_SIGMAS * self.split_std_hz + _FLOOR_REL * zmean
        return _floored(lo, hi, rate, valid, zero.upper_hz - zero.lower_hz, zmean, tol)

    def estimate_scalar_at(
        self, lower_hz: float, upper_hz: float, whirl: float, temperature_k: float
    ) -> tuple[float, bool]:
        """``estimate_at`` for one pair in plain floats, bit for bit the same."""
        if not self.compensation:
            return self.estimate_scalar(lower_hz, upper_hz, whirl)
        c0 = self.op.coefficients
        dt = float(temperature_k) - self.thermal.reference_temperature_k
        kp = c0.k_p + self._dk_dt[0] * dt
        kq = c0.k_q + self._dk_dt[1] * dt
        point = ReducedPoint(coefficients_at(self.op, k_p=kp, k_q=kq), self.op.time_ref_s)
        rate, valid = invert_rate_scalar(point, lower_hz, upper_hz, whirl)  # type: ignore[arg-type]
        if valid:
            return rate, True
        zero = frequency_pair_scalar(point.coefficients, point.time_ref_s, 0.0, kp, kq)
        if zero is None:
            return rate, False
        zmean = 0.5 * (zero[0] + zero[1])
        tol = FLOOR_SIGMAS * self.split_std_hz + _FLOOR_REL * zmean
        floor = _at_floor(float(lower_hz), float(upper_hz), zero[1] - zero[0], zmean, tol)
        return (0.0, True) if floor else (rate, False)

    def _magnitude(
        self, mean_hz: NDArray[np.float64], split_hz: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """|rate| of a pair with this mean and a split of this (signed) size, sign of the split."""
        s = np.abs(split_hz)
        rate, _ = self.estimate(mean_hz - 0.5 * s, mean_hz + 0.5 * s, 1)
        return np.asarray(np.sign(split_hz) * np.abs(rate))

    def rate_variance(self, rate_rad_s: ArrayLike) -> NDArray[np.float64]:
        """Variance (rad^2/s^2) of the estimate at this true rate, from the split noise.

        Sigma-point propagation: the split at the rate, moved by one standard deviation each
        way, through the inversion. In the linear regime this is noise gain^2 x split variance;
        where the split is quadratic in the rate (mismatched modes) it stays finite and honest.
        """
        r = np.atleast_1d(np.abs(np.asarray(rate_rad_s, dtype=float)))
        if self._variance_std_hz == 0.0:
            return np.asarray(np.full(r.shape, VARIANCE_FLOOR_RAD2_S2))
        sweep = coupled_frequencies(self.op, r)
        return self.variance_from_pair(sweep.lower_hz, sweep.upper_hz)

    def variance_from_pair(self, lower_hz: ArrayLike, upper_hz: ArrayLike) -> NDArray[np.float64]:
        """``rate_variance`` at the rate that produces this (true or estimated) pair."""
        lo = np.atleast_1d(np.asarray(lower_hz, dtype=float))
        hi = np.atleast_1d(np.asarray(upper_hz, dtype=float))
        if self._variance_std_hz == 0.0:
            return np.asarray(np.full(np.broadcast(lo, hi).shape, VARIANCE_FLOOR_RAD2_S2))
        # Non-finite input (refused upstream, but possible here) maps to the floor below.
        with np.errstate(invalid="ignore", over="ignore"):
            mean = 0.5 * (lo + hi)
            split = hi - lo
            up = self._magnitude(mean, split + self._variance_std_hz)
            down = self._magnitude(mean, split - self._variance_std_hz)
            var = (0.5 * (up - down)) ** 2
        return np.asarray(
            np.maximum(
                np.where(np.isfinite(var), var, VARIANCE_FLOOR_RAD2_S2), VARIANCE_FLOOR_RAD2_S2
            )
        )

    def variance_scalar(self, lower_hz: float, upper_hz: float) -> float:
        """``variance_from_pair`` for one pair in plain floats, bit for bit (the hot path)."""
        sigma = self._variance_std_hz
        if sigma == 0.0:
            return VARIANCE_FLOOR_RAD2_S2
        lo, hi = float(lower_hz), float(upper_hz)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return VARIANCE_FLOOR_RAD2_S2
        mean = 0.5 * (lo + hi)
        split = hi - lo
        up = self._magnitude_scalar(mean, split + sigma)
        down = self._magnitude_scalar(mean, split - sigma)
        half = 0.5 * (up - down)
        var = half * half
        if not math.isfinite(var):
            return VARIANCE_FLOOR_RAD2_S2
        return max(var, VARIANCE_FLOOR_RAD2_S2)

    def _magnitude_scalar(self, mean_hz: float, split_hz: float) -> float:
        s = abs(split_hz)
        rate, _ = self.estimate_scalar(mean_hz - 0.5 * s, mean_hz + 0.5 * s, 1)
        return math.copysign(abs(rate), split_hz) if split_hz != 0.0 else 0.0


class VarianceCache:
    """The estimate's variance on a per-sample path, recomputed only when |rate| has moved.

    One rule for both nodes: recompute when |rate| differs from the |rate| of the last
    computation by more than ``VARIANCE_REFRESH_REL`` of the larger of the two, plus a
    slack for the spread of the rate itself. The variance varies slowly with the rate and
    costs ~100 us to propagate, so this keeps it within ~0.2 % at a fraction of the cost.

    Args:
        estimator: the estimator whose variance is cached.
        measured_rate: True where the rate is itself an estimate (rate_estimator): its jitter
            of one standard deviation is not a change of rate, so the slack is one standard
            deviation; False for the exact rate the simulator applies (no slack).
    """

    def __init__(self, estimator: RateEstimator, *, measured_rate: bool) -> None:
        self.estimator = estimator
        self._measured = measured_rate
        self._var = 0.0
        self._at: float | None = None

    def due(self, rate_rad_s: float) -> bool:
        """The rule says recompute at this rate (else :attr:`value` stands)."""
        a = abs(rate_rad_s)
        at = self._at
        slack = self._var**0.5 if self._measured else 0.0
        return at is None or abs(a - at) > VARIANCE_REFRESH_REL * max(a, at) + slack

    @property
    def value(self) -> float:
        """The variance last computed (0 before the first)."""
        return self._var

    def variance(self, rate_rad_s: float, lower_hz: float, upper_hz: float) -> float:
        """Variance (rad^2/s^2) at this rate, whose pair is (lower_hz, upper_hz)."""
        if self.due(rate_rad_s):
            self._var = self.estimator.variance_scalar(lower_hz, upper_hz)
            self._at = abs(rate_rad_s)
        return self._var
