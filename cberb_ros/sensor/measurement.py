"""Measurement model of the FM gyroscope: frequency trackers, whirl sign, sampling.

One simulator serves the node (``step``, one sample per call) and the offline simulator
(``simulate``, whole arrays). Both consume the same random stream in the same order and do
the same floating-point operations, so for one seed they give the same numbers bit for bit,
however the samples are split between calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.errors import ParameterError
from ..model.gyroscopic import coupled_frequencies, whirl_sign
from ..model.parameters import check_finite
from ..model.reduced import OperatingPoint
from .estimation import RateEstimator, VarianceCache
from .noise import NoiseSettings
from .operating import max_rate_rad_s

__all__ = ["FmGyroSimulator", "Measurement", "Sample"]

_BLOCK = 1024  # rows of random numbers drawn at a time by ``step``
_COLUMNS = 3  # white noise of the lower-mode tracker, of the upper-mode tracker, drift


class Sample(NamedTuple):
    """One sample of the simulated sensor."""

    rate_rad_s: float  # rate applied to the model (the command, clamped)
    lower_hz: float
    upper_hz: float
    whirl: int  # whirl sign of the measured lower mode: +1, -1, 0 undetermined
    rate_estimate_rad_s: float  # 0 where not valid
    valid: bool
    rate_variance: float  # rad^2/s^2, predicted for the estimate
    clamped: bool


@dataclass(frozen=True)
class Measurement:
    """A block of samples from ``FmGyroSimulator.simulate``; arrays of one length."""

    rate_rad_s: NDArray[np.float64]
    lower_hz: NDArray[np.float64]
    upper_hz: NDArray[np.float64]
    whirl: NDArray[np.int8]
    rate_estimate_rad_s: NDArray[np.float64]
    valid: NDArray[np.bool_]
    rate_variance: NDArray[np.float64]
    clamped: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.rate_rad_s.size)

    def sample(self, i: int) -> Sample:
        """Sample ``i`` as a record."""
        return Sample(
            float(self.rate_rad_s[i]),
            float(self.lower_hz[i]),
            float(self.upper_hz[i]),
            int(self.whirl[i]),
            float(self.rate_estimate_rad_s[i]),
            bool(self.valid[i]),
            float(self.rate_variance[i]),
            bool(self.clamped[i]),
        )


class FmGyroSimulator:
    """The sensor at one operating point: true frequencies, trackers, whirl, rate estimate.

    Per sample k at rate Omega_k (clamped to ``max_rate_rad_s``), with the model's lower and
    upper frequencies f_k and the tracker pole phi = exp(-2 pi B / fs):

        tracked_k = phi tracked_{k-1} + (1 - phi) f_k        (tracker lag, both modes)
        noise_k   = phi noise_{k-1} + sqrt(1 - phi^2) sigma w_k   (independent per mode)
        drift_k   = drift_{k-1} + drift_density sqrt(dt) w'_k      (common to both modes)

    and the reported pair is the sorted tracked + noise + drift. The whirl sign is the model's
    (from the eigenvector) for the true lower mode; if noise swaps the two trackers' order it
    flips, because the reported lower mode is then the other one. At exactly zero rate the
    ideal sensor reports 0 (undetermined); the noisy one reports the order of its trackers,
    so at mode matching its estimate is unbiased around zero. The estimate is
    ``RateEstimator.estimate`` (``invert_rate_unchecked``), the path ``rate_estimator`` uses.

    Args:
        op: operating point.
        noise: tracker noise; ``NoiseSettings(enabled=False)`` is the ideal sensor.
        sample_rate_hz: sample rate, Hz.
        seed: seed of the random stream (None: fresh entropy).
    """

    def __init__(
        self,
        op: OperatingPoint,
        noise: NoiseSettings | None = None,
        *,
        sample_rate_hz: float = 200.0,
        seed: int | None = 0,
    ) -> None:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ParameterError(f"seed={seed!r}; allowed: an integer >= 0 or None")
        self._rng = np.random.default_rng(seed)
        self._buffer = np.empty((0, _COLUMNS))
        self._pos = 0
        # Tracker states: signal (None: lock on the next sample), noise, drift.
        self._sig: tuple[float, float] | None = None
        self._noise_state = (0.0, 0.0)
        self._drift = 0.0
        self._last_rate: float | None = None
        self._last_true: tuple[float, float, int, float] = (0.0, 0.0, 0, 0.0)
        self._last_applied: tuple[float, bool] = (0.0, False)
        self._ideal: Sample | None = None
        self._op = op
        self._noise = noise if noise is not None else NoiseSettings()
        self._fs = check_finite("sample_rate_hz", sample_rate_hz, unit="Hz", positive=True)
        self._configure()

    # Configuration -------------------------------------------------------------------------
    def _configure(self) -> None:
        n = self._noise
        self._estimator = RateEstimator(self._op, n)
        self._variance = VarianceCache(self._estimator, measured_rate=False)
        self._max_rate = max_rate_rad_s(self._op)
        phi = n.pole(self._fs)
        self._phi = phi
        self._gain = 1.0 - phi
        self._noise_gain = math.sqrt(max(0.0, 1.0 - phi * phi)) * n.frequency_std_hz
        self._drift_step = n.drift_hz_per_sqrt_s * math.sqrt(1.0 / self._fs)
        self._last_rate = None

    def retune(
        self,
        *,
        op: OperatingPoint | None = None,
        noise: NoiseSettings | None = None,
        sample_rate_hz: float | None = None,
    ) -> None:
        """Change the operating point, noise or sample rate, keeping the random stream.

        A new operating point relocks the trackers on the next sample (no transient from
        the old frequencies); noise and drift states carry on.
        """
        if sample_rate_hz is not None:
            self._fs = check_finite("sample_rate_hz", sample_rate_hz, unit="Hz", positive=True)
        if op is not None and op != self._op:
            self._op = op
            self._sig = None
        if noise is not None:
            if noise.enabled != self._noise.enabled:
                self._sig = None
            self._noise = noise
        self._configure()

    @property
    def op(self) -> OperatingPoint:
        return self._op

    @property
    def noise(self) -> NoiseSettings:
        return self._noise

    @property
    def sample_rate_hz(self) -> float:
        return self._fs

    @property
    def estimator(self) -> RateEstimator:
        return self._estimator

    @property
    def max_rate_rad_s(self) -> float:
        """Largest |rate| applied to the model; commands beyond are clamped to it."""
        return self._max_rate

    # Random stream -------------------------------------------------------------------------
    def _draw(self, n: int) -> NDArray[np.float64]:
        """Next ``n`` rows of the stream (buffered rows first, so any split gives one stream)."""
        left = self._buffer.shape[0] - self._pos
        if n <= left:
            out = self._buffer[self._pos : self._pos + n]
            self._pos += n
            return out
        head = self._buffer[self._pos :]
        self._buffer = np.empty((0, _COLUMNS))
        self._pos = 0
        return np.concatenate([head, self._rng.standard_normal((n - left, _COLUMNS))])

    def _row(self) -> NDArray[np.float64]:
        if self._pos >= self._buffer.shape[0]:
            self._buffer = self._rng.standard_normal((_BLOCK, _COLUMNS))
            self._pos = 0
        row = self._buffer[self._pos]
        self._pos += 1
        return row

    # Samples -------------------------------------------------------------------------------
    def _clamp(self, rate: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        if not np.all(np.isfinite(rate)):
            bad = rate[~np.isfinite(rate)].flat[0]
            raise ParameterError(f"rate_rad_s={bad!r} is not finite; allowed: a finite rate")
        clamped = np.abs(rate) > self._max_rate
        return np.asarray(np.clip(rate, -self._max_rate, self._max_rate)), np.asarray(clamped)

    def step(self, rate_rad_s: float) -> Sample:
        """One sample at this rate (rad/s); cheap when the rate repeats.

        The predicted variance is refreshed by ``VarianceCache``'s rule (when |rate| has moved
        by more than 0.1 % since it was last computed), so it may differ from ``simulate``'s
        by about that much; frequencies, whirl and estimate are the same bit for bit.
        """
        rate = float(rate_rad_s)
        if rate != self._last_rate:
            r, cl = self._clamp(np.array([rate]))
            sweep = coupled_frequencies(self._op, r)
            base = int(whirl_sign(self._op, r)[0])
            f_lo, f_hi = float(sweep.lower_hz[0]), float(sweep.upper_hz[0])
            var = self._variance.variance(float(r[0]), f_lo, f_hi)
            self._last_true = (f_lo, f_hi, base, var)
            self._last_rate = rate
            self._last_applied = (float(r[0]), bool(cl[0]))
            self._ideal = None
        applied, clamped = self._last_applied
        f_lo, f_hi, base, var = self._last_true
        if not self._noise.enabled:
            if self._ideal is None:
                est, ok = self._estimator.estimate_scalar(f_lo, f_hi, base)
                self._ideal = Sample(applied, f_lo, f_hi, base, est, ok, var, clamped)
            return self._ideal
        w = self._row()
        if self._sig is None:
            self._sig = (f_lo, f_hi)
        phi, g, c = self._phi, self._gain, self._noise_gain
        s_lo = g * f_lo + phi * self._sig[0]
        s_hi = g * f_hi + phi * self._sig[1]
        n_lo = c * w[0] + phi * self._noise_state[0]
        n_hi = c * w[1] + phi * self._noise_state[1]
        self._drift = float(self._drift + self._drift_step * w[2])
        self._sig = (s_lo, s_hi)
        self._noise_state = (float(n_lo), float(n_hi))
        lo = float((s_lo + n_lo) + self._drift)
        hi = float((s_hi + n_hi) + self._drift)
        whirl = base if base != 0 else 1
        if lo > hi:
            lo, hi, whirl = hi, lo, -whirl
        est, valid = self._estimator.estimate_scalar(lo, hi, whirl)
        return Sample(applied, lo, hi, whirl, est, valid, var, clamped)

    def simulate(self, rate_rad_s: ArrayLike) -> Measurement:
        """Samples at every rate of a 1-D array (one per sample period), vectorised.

        Continues from the simulator's state, so consecutive calls (and ``step`` calls in
        between) form one record.
        """
        rate_in = np.atleast_1d(np.asarray(rate_rad_s, dtype=float))
        if rate_in.ndim != 1:
            raise ParameterError(f"rate_rad_s has shape {rate_in.shape}; allowed: a 1-D array")
        rate, clamped = self._clamp(rate_in)
        n = rate.size
        sweep = coupled_frequencies(self._op, rate)
        base = whirl_sign(self._op, rate)
        var = self._estimator.variance_from_pair(sweep.lower_hz, sweep.upper_hz)
        self._last_rate = None
        if n == 0 or not self._noise.enabled:
            lo, hi, whirl = sweep.lower_hz, sweep.upper_hz, base
        else:
            from scipy.signal import lfilter  # lazily: a slow import the nodes never need

            w = self._draw(n)
            if self._sig is None:
                self._sig = (float(sweep.lower_hz[0]), float(sweep.upper_hz[0]))
            phi = self._phi
            x = np.empty((n, 4))
            x[:, 0] = self._gain * sweep.lower_hz
            x[:, 1] = self._gain * sweep.upper_hz
            x[:, 2] = self._noise_gain * w[:, 0]
            x[:, 3] = self._noise_gain * w[:, 1]
            state = np.array([self._sig[0], self._sig[1], *self._noise_state])
            y = lfilter([1.0], [1.0, -phi], x, axis=0, zi=(phi * state)[None, :])[0]
            drift = np.cumsum(np.concatenate([[self._drift], self._drift_step * w[:, 2]]))[1:]
            self._sig = (float(y[-1, 0]), float(y[-1, 1]))
            self._noise_state = (float(y[-1, 2]), float(y[-1, 3]))
            self._drift = float(drift[-1])
            a = (y[:, 0] + y[:, 2]) + drift
            b = (y[:, 1] + y[:, 3]) + drift
            swapped = a > b
            lo = np.where(swapped, b, a)
            hi = np.where(swapped, a, b)
            nz = np.where(base == 0, 1, base)
            whirl = np.where(swapped, -nz, nz).astype(np.int8)
        est, ok = self._estimator.estimate(lo, hi, whirl)
        return Measurement(
            rate_rad_s=rate,
            lower_hz=np.asarray(lo, dtype=float),
            upper_hz=np.asarray(hi, dtype=float),
            whirl=np.asarray(whirl, dtype=np.int8),
            rate_estimate_rad_s=np.asarray(est, dtype=float),
            valid=np.asarray(ok, dtype=bool),
            rate_variance=np.asarray(var, dtype=float),
            clamped=clamped,
        )
