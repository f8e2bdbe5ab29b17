"""Measurement model of the FM gyroscope: frequency trackers, whirl sign, sampling.

One simulator serves the node (``step``, one sample per call) and the offline simulator
(``simulate``, whole arrays). Both consume the same random stream in the same order and do
the same floating-point operations, so for one seed they give the same numbers bit for bit,
however the samples are split between calls.

A linear acceleration (``acceleration_m_s2``: the sensor-frame specific force an IMU's
``linear_acceleration`` carries, gravity included) moves each mode's stiffness through the
static deflection it causes (``sensor.acceleration``); without one, nothing changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..interfaces import celsius_to_kelvin, kelvin_to_celsius
from ..model.errors import ParameterError
from ..model.gyroscopic import (
    coupled_frequencies,
    frequencies_from_coefficients,
    frequency_pair_scalar,
    whirl_sign,
)
from ..model.parameters import check_finite
from ..model.reduced import OperatingPoint
from ..model.sensitivity import coefficients_at
from ..model.thermal import SILICON, ThermalProperties
from .acceleration import AccelerationModel, acceleration_model, device_axes
from .errors import ErrorModel, ErrorStream, build_error_model, tracker_densities
from .estimation import RateEstimator, VarianceCache
from .noise import NoiseSettings
from .operating import max_rate_rad_s
from .temperature import TemperatureSettings

__all__ = ["FmGyroSimulator", "Measurement", "Sample"]

_BLOCK = 1024  # rows of random numbers drawn at a time by ``step``
_COLUMNS = 3  # white noise of the lower-mode tracker, of the upper-mode tracker, drift


_T = TypeVar("_T")


class _ReadOnly(Generic[_T]):
    """A read-only attribute that returns a private one (``op`` returns ``_op``)."""

    def __init__(self, private: str) -> None:
        self._private = private

    def __get__(self, obj: object, owner: type | None = None) -> _T:
        value: _T = getattr(obj, self._private)
        return value

    def __set__(self, obj: object, value: object) -> None:
        raise AttributeError(f"{self._private[1:]} is read-only; use retune()")


def _child(seq: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """Child ``key`` of a SeedSequence, without counting it as spawned (reproducible)."""
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, key))


def _via_celsius(temperature_k: Any) -> Any:
    """The sensed temperature as rate_estimator reads it back from sensor_msgs/Temperature
    (degrees Celsius): the same float, so both invert at the same temperature."""
    return celsius_to_kelvin(kelvin_to_celsius(temperature_k))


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
    temperature_k: float = 300.0  # what the on-chip sensor reads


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
    temperature_k: NDArray[np.float64] | None = None  # sensed; None: not recorded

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
            300.0 if self.temperature_k is None else float(self.temperature_k[i]),
        )


class FmGyroSimulator:
    """The sensor at one operating point: true frequencies, trackers, whirl, rate estimate.

    Per sample k at rate Omega_k (clamped to ``max_rate_rad_s``), with the model's lower and
    upper frequencies f_k and the tracker pole phi = exp(-2 pi B / fs):

        tracked_k = phi tracked_{k-1} + (1 - phi) f_k        (tracker lag, both modes)
        noise_k   = phi noise_{k-1} + (1 - phi) d sqrt(fs / 2) w_k   (independent per mode)
        drift_k   = drift_{k-1} + drift_density sqrt(dt) w'_k      (common to both modes)

    and the reported pair is the sorted tracked + noise + drift. The whirl sign is the model's
    (from the eigenvector) for the true lower mode; if noise swaps the two trackers' order it
    flips, because the reported lower mode is then the other one. At exactly zero rate the
    modes do not whirl: the ideal sensor reports 0 (undetermined); the noisy one reports +1
    where the lower mode at rest is the sense mode (the detuning m_p k_q - m_q k_p at the
    sample's stiffnesses >= 0, or within its round-off of 0: ``model.numerics``) and -1
    where it is the drive mode, again flipped by a swap.
    Its estimate at rest is then the signed detuning's split over the slope: linear in the
    detuning, so unbiased where the error sources detune both ways, and one steady reading
    where a load or temperature holds a detuning (a fixed +1 would read the noise's split
    |detuning| as a positive rate, ``sensor.rectification``). The estimate is
    ``RateEstimator.estimate`` (``invert_rate_unchecked``), the path ``rate_estimator`` uses.

    The physical error sources (``errors``): each tracker's white noise is its readout's and
    its mode's Brownian noise together; the bias references' deviations dV and the
    temperature T move the single-mode stiffnesses, k_p + dk_p/dV dV_s + dk_p/dT (T - T_ref)
    and likewise k_q, so the true frequencies f_k are the closed form at those stiffnesses,
    while the estimator inverts with the nominal ones (or, with temperature compensation, at
    the sensed temperature). A mode-matching loop, when on, adds a drive-bias correction
    that holds the point's rest detuning, through a first-order loop of its bandwidth.

    Acceleration: ``step`` and ``simulate`` take the sample's specific force (m/s^2, sensor
    frame, gravity included); without it the constant ``acceleration_m_s2`` applies, and
    without that none (the output is then bit for bit the acceleration-free model's). It adds
    the cubic shifts of ``AccelerationModel`` to k_p and k_q before the frequencies are
    formed; the estimator, which does not know the acceleration, turns the shift into a
    rate error (and a mode-matching loop, when on, pulls the rest detuning it causes back).

    Args:
        op: operating point.
        noise: error sources; ``NoiseSettings(enabled=False)`` is the ideal sensor.
        sample_rate_hz: sample rate, Hz.
        seed: seed of the random streams (None: fresh entropy). A SeedSequence (one gyro
            of a three-axis unit, ``three_axis.axis_seed``) seeds the trackers from its
            child 0 and the error sources from its child 1.
        thermal: the material's temperature coefficients.
        temperature: the device's temperature, its sensor, compensation, tracking.
        sensitive_axis: the sensor-frame axis (x, y, z) of the device's beam and spin axis;
            it maps an acceleration into the device's frame (``sensor.acceleration``).
        acceleration_m_s2: constant specific force (x, y, z), m/s^2, used when a sample
            brings none; None: no acceleration.
    """

    def __init__(
        self,
        op: OperatingPoint,
        noise: NoiseSettings | None = None,
        *,
        sample_rate_hz: float = 200.0,
        seed: int | np.random.SeedSequence | None = 0,
        thermal: ThermalProperties = SILICON,
        temperature: TemperatureSettings | None = None,
        sensitive_axis: str = "x",
        acceleration_m_s2: ArrayLike | None = None,
    ) -> None:
        device_axes(sensitive_axis)  # validates
        self._axis = sensitive_axis
        self._acc_const = _check_acceleration(acceleration_m_s2)
        self._acc_model: AccelerationModel | None = None
        self._acc_seen = acceleration_m_s2 is not None
        error_seed: int | np.random.SeedSequence | None = None
        if isinstance(seed, np.random.SeedSequence):
            tracker_seed: int | np.random.SeedSequence | None = _child(seed, 0)
            error_seed = _child(seed, 1)
        elif seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ParameterError(f"seed={seed!r}; allowed: an integer >= 0 or None")
        else:
            tracker_seed = error_seed = seed
        self._seed = error_seed
        self._rng = np.random.default_rng(tracker_seed)
        self._buffer = np.empty((0, _COLUMNS))
        self._pos = 0
        # Tracker states: signal (None: lock on the next sample), noise, drift.
        self._sig: tuple[float, float] | None = None
        self._noise_state = (0.0, 0.0)
        self._drift = 0.0
        self._last_rate: float | None = None
        # At the last rate: (whirl sign, variance), the nominal pair (None: not solved yet,
        # a perturbed sample re-solves its own), (applied rate, clamped).
        self._last_true: tuple[int, float] = (0, 0.0)
        self._last_pair: tuple[float, float] | None = None
        self._last_applied: tuple[float, bool] = (0.0, False)
        self._ideal: Sample | None = None
        self._op = op
        self._noise = noise if noise is not None else NoiseSettings()
        self._thermal = thermal
        self._temperature = temperature if temperature is not None else TemperatureSettings()
        self._fs = check_finite("sample_rate_hz", sample_rate_hz, unit="Hz", positive=True)
        # Temperature: T_k = base + rate (k - k0) / fs; mode-matching correction (V, drive).
        self._k = 0
        self._t_base = self._temperature.temperature_k
        self._t_k0 = 0
        self._track = 0.0
        # The detuning m_p k_q - m_q k_p of the last perturbed sample (its whirl at rest).
        self._detuning = 0.0
        # A detuning within its round-off of zero (model.numerics) is a matched rest: +1.
        self._detuning_band = op.coefficients.detuning_resolution
        self._stream: ErrorStream | None = None
        self._configure()

    # Configuration -------------------------------------------------------------------------
    def _configure(self) -> None:
        n = self._noise
        t = self._temperature
        self._estimator = RateEstimator(
            self._op,
            n,
            temperature_k=t.temperature_k,
            thermal=self._thermal,
            compensation=t.temperature_compensation,
            sample_rate_hz=self._fs,
        )
        self._variance = VarianceCache(self._estimator, measured_rate=False)
        self._max_rate = max_rate_rad_s(self._op)
        phi = n.pole(self._fs)
        self._phi = phi
        self._gain = 1.0 - phi
        # White frequency noise of one-sided density d, sampled at fs, is a sequence of
        # variance d^2 fs / 2; through the tracker's own low-pass (1 - phi) / (1 - phi z^-1)
        # its low-frequency density stays d whatever fs (the ARW does not depend on the
        # sample rate), and its variance tends to d^2 pi B / 2 for fs >> B.
        nyquist = math.sqrt(0.5 * self._fs) if n.enabled else 0.0
        lo, hi = tracker_densities(self._op, n, t.temperature_k)
        self._noise_gain = ((1.0 - phi) * (lo * nyquist), (1.0 - phi) * (hi * nyquist))
        self._drift_step = n.drift_hz_per_sqrt_s * math.sqrt(1.0 / self._fs)
        em = build_error_model(self._op, n, self._thermal, t, self._fs)
        self._errors = em
        if self._stream is None:
            self._stream = ErrorStream(em, self._seed)
        else:
            self._stream.retune(em)
        c = self._op.coefficients
        self._perturbed = em.perturbed
        self._k0 = (c.k_p, c.k_q)
        self._dk = (em.dk_p_dv_per_v, em.dk_p_dt_per_k, em.dk_q_dv_per_v, em.dk_q_dt_per_k)
        g_mm = 1.0 - math.exp(-2.0 * math.pi * t.mode_match_tracking_bandwidth_hz / self._fs)
        # The loop drives the rest detuning m_p k_q - m_q k_p back to the point's own.
        self._track_gain = (
            (-g_mm / (c.m_p * em.dk_q_dv_per_v), 1.0 - g_mm)
            if em.tracking and em.dk_q_dv_per_v != 0.0
            else None
        )
        self._last_rate = None
        # Built here once accelerations are in use (about 15 ms per point): a retune pays it,
        # not the next sample.
        self._acc_model = acceleration_model(self._op, self._axis) if self._acc_seen else None

    def _shift(self) -> AccelerationModel:
        """The acceleration model of the current point and axis (built on first use)."""
        if self._acc_model is None:
            self._acc_model = acceleration_model(self._op, self._axis)
            self._acc_seen = True
        return self._acc_model

    def set_acceleration(self, acceleration_m_s2: ArrayLike | None) -> None:
        """The constant specific force (x, y, z), m/s^2, of samples that bring none; None:
        no acceleration."""
        self._acc_const = _check_acceleration(acceleration_m_s2)
        if self._acc_const is not None:
            self._shift()

    def retune(
        self,
        *,
        op: OperatingPoint | None = None,
        noise: NoiseSettings | None = None,
        sample_rate_hz: float | None = None,
        temperature: TemperatureSettings | None = None,
        sensitive_axis: str | None = None,
    ) -> None:
        """Change the operating point, noise, sample rate, temperature settings or axis.

        The random streams carry on. A new operating point relocks the trackers on the next
        sample (no transient from the old frequencies); noise and drift states carry on. A
        new ``temperature_k`` restarts the ramp from it.
        """
        if temperature is not None and temperature != self._temperature:
            if temperature.temperature_k != self._temperature.temperature_k:
                self.set_temperature(temperature.temperature_k)
            self._temperature = temperature
        if sample_rate_hz is not None:
            self._fs = check_finite("sample_rate_hz", sample_rate_hz, unit="Hz", positive=True)
        if sensitive_axis is not None:
            device_axes(sensitive_axis)
            self._axis = sensitive_axis
        if op is not None and op != self._op:
            self._op = op
            self._sig = None
        if noise is not None:
            if noise.enabled != self._noise.enabled:
                self._sig = None
            self._noise = noise
        self._configure()

    def set_temperature(self, temperature_k: float) -> None:
        """The device's temperature from now on (an input topic, a new setting); the ramp
        continues from it."""
        self._t_base = check_finite("temperature_k", temperature_k, unit="K", positive=True)
        self._t_k0 = self._k

    # Read-only views of the simulator's state.
    op = _ReadOnly[OperatingPoint]("_op")
    errors = _ReadOnly[ErrorModel]("_errors")
    temperature = _ReadOnly[TemperatureSettings]("_temperature")
    noise = _ReadOnly[NoiseSettings]("_noise")
    sample_rate_hz = _ReadOnly[float]("_fs")
    estimator = _ReadOnly[RateEstimator]("_estimator")
    sensitive_axis = _ReadOnly[str]("_axis")

    @property
    def acceleration_m_s2(self) -> tuple[float, float, float] | None:
        """The constant specific force of samples that bring none (None: no acceleration)."""
        return self._acc_const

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

    def step(
        self,
        rate_rad_s: float,
        acceleration_m_s2: tuple[float, float, float] | None = None,
        sensed_k: float | None = None,
    ) -> Sample:
        """One sample at this rate (rad/s); cheap when the rate repeats.

        ``acceleration_m_s2``: the sample's specific force (x, y, z), m/s^2, sensor frame,
        gravity included; None takes the constant one (see the class).

        The predicted variance is refreshed by ``VarianceCache``'s rule (when |rate| has moved
        by more than 0.1 % since it was last computed), so it may differ from ``simulate``'s
        by about that much; frequencies, whirl and estimate are the same bit for bit.
        ``sensed_k`` replaces this gyro's own temperature-sensor reading (a three-axis unit
        has one sensor); its own sensor noise is still drawn, so the stream is unchanged.
        """
        rate = float(rate_rad_s)
        if rate != self._last_rate:
            # A new rate: the closed forms in plain floats, bit for bit simulate()'s numpy.
            if not math.isfinite(rate):
                raise ParameterError(f"rate_rad_s={rate!r} is not finite; allowed: a finite rate")
            top = self._max_rate
            r = min(max(rate, -top), top)
            wg = r * self._op.coefficients.g
            self._last_rate = rate
            self._last_applied = (r, abs(rate) > top)
            self._last_pair = None
            self._ideal = None
            cache = self._variance
            var = cache.variance(r, *self._nominal_pair(r)) if cache.due(r) else cache.value
            self._last_true = ((wg > 0) - (wg < 0), var)
        applied, clamped = self._last_applied
        base, var = self._last_true
        noisy = self._noise.enabled
        acc = self._acc_const if acceleration_m_s2 is None else acceleration_m_s2
        shift: tuple[float, float] | None = None
        if acc is not None:
            ax, ay, az = (float(acc[0]), float(acc[1]), float(acc[2]))
            if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
                raise ParameterError(
                    f"acceleration_m_s2={[ax, ay, az]!r} is not finite; allowed: finite m/s^2"
                )
            shift = self._shift().shift(ax, ay, az)
        if not (noisy or self._perturbed or shift is not None):
            if self._ideal is None:
                f_lo, f_hi = self._nominal_pair(applied)
                est, ok = self._estimator.estimate_scalar(f_lo, f_hi, base)
                self._ideal = Sample(applied, f_lo, f_hi, base, est, ok, var, clamped, self._t_base)
            return self._ideal
        k = self._k
        self._k = k + 1
        dvs = dvd = tn = 0.0
        if noisy:
            assert self._stream is not None
            dvs, dvd, tn = self._stream.next()
        temp = self._t_base + self._temperature.temperature_rate_k_per_s * (
            (k - self._t_k0) / self._fs
        )
        sensed = _via_celsius(temp + tn) if sensed_k is None else sensed_k
        pair = None
        if self._perturbed or shift is not None:
            pair = self._perturbed_pair(applied, dvs, dvd, temp, shift)
        f_lo, f_hi = self._nominal_pair(applied) if pair is None else pair
        if not noisy:
            est, ok = self._estimator.estimate_scalar_at(f_lo, f_hi, base, sensed)
            return Sample(applied, f_lo, f_hi, base, est, ok, var, clamped, sensed)
        w = self._row()
        if self._sig is None:
            self._sig = (f_lo, f_hi)
        phi, g = self._phi, self._gain
        c_lo, c_hi = self._noise_gain
        s_lo = g * f_lo + phi * self._sig[0]
        s_hi = g * f_hi + phi * self._sig[1]
        n_lo = c_lo * w[0] + phi * self._noise_state[0]
        n_hi = c_hi * w[1] + phi * self._noise_state[1]
        self._drift = float(self._drift + self._drift_step * w[2])
        self._sig = (s_lo, s_hi)
        self._noise_state = (float(n_lo), float(n_hi))
        lo = float((s_lo + n_lo) + self._drift)
        hi = float((s_hi + n_hi) + self._drift)
        if base != 0:
            whirl = base
        else:
            perturbed = self._perturbed or shift is not None
            detuning = self._detuning if perturbed else self._op.coefficients.delta0
            whirl = 1 if detuning >= -self._detuning_band else -1
        if lo > hi:
            lo, hi, whirl = hi, lo, -whirl
        est, valid = self._estimator.estimate_scalar_at(lo, hi, whirl, sensed)
        return Sample(applied, lo, hi, whirl, est, valid, var, clamped, sensed)

    def _nominal_pair(self, applied_rad_s: float) -> tuple[float, float]:
        """The unperturbed (lower, upper) Hz at the current applied rate, solved once per rate."""
        pair = self._last_pair
        if pair is None:
            c = self._op.coefficients
            pair = frequency_pair_scalar(c, self._op.time_ref_s, applied_rad_s, c.k_p, c.k_q)
            if pair is None:  # unstable (clamping keeps the rate out of it): the general path
                sweep = coupled_frequencies(self._op, np.array([applied_rad_s]))
                pair = (float(sweep.lower_hz[0]), float(sweep.upper_hz[0]))
            self._last_pair = pair
        return pair

    def _perturbed_pair(
        self,
        rate: float,
        dvs: float,
        dvd: float,
        temp: float,
        shift: tuple[float, float] | None = None,
    ) -> tuple[float, float] | None:
        """True (lower, upper) at these bias deviations, temperature and acceleration shift
        (dk_p, dk_q); the loop steps, and ``_detuning`` is this sample's."""
        a_pv, a_pt, a_qv, a_qt = self._dk
        dt = temp - self._thermal.reference_temperature_k
        dkp = a_pv * dvs + a_pt * dt
        dkq0 = a_qv * dvd + a_qt * dt
        if shift is not None:
            dkp = dkp + shift[0]
            dkq0 = dkq0 + shift[1]
        dkq = dkq0 + a_qv * self._track
        kp0, kq0 = self._k0
        kp = kp0 + dkp
        kq = kq0 + dkq
        c = self._op.coefficients
        self._detuning = c.delta0 + (c.m_p * dkq - c.m_q * dkp)
        if self._track_gain is not None:
            m0 = (c.m_p * (kq0 + dkq0) - c.m_q * kp) - c.delta0
            b0, pole = self._track_gain
            self._track = b0 * m0 + pole * self._track
        return frequency_pair_scalar(self._op.coefficients, self._op.time_ref_s, rate, kp, kq)

    def simulate(
        self,
        rate_rad_s: ArrayLike,
        acceleration_m_s2: ArrayLike | None = None,
        sensed_k: NDArray[np.float64] | None = None,
    ) -> Measurement:
        """Samples at every rate of a 1-D array (one per sample period), vectorised.

        Continues from the simulator's state, so consecutive calls (and ``step`` calls in
        between) form one record. ``acceleration_m_s2``: (n, 3) specific forces (x, y, z),
        m/s^2, one per sample, or one (3,) for all; None takes the constant one.
        ``sensed_k``: as for ``step``, one per sample.
        """
        rate_in = np.atleast_1d(np.asarray(rate_rad_s, dtype=float))
        if rate_in.ndim != 1:
            raise ParameterError(f"rate_rad_s has shape {rate_in.shape}; allowed: a 1-D array")
        rate, clamped = self._clamp(rate_in)
        n = rate.size
        acc_in = self._acc_const if acceleration_m_s2 is None else acceleration_m_s2
        shift = None
        if acc_in is not None:
            shift = self._shift().shifts(_acceleration_rows(acc_in, n))
        sweep = coupled_frequencies(self._op, rate)
        base = whirl_sign(self._op, rate)
        var = self._estimator.variance_from_pair(sweep.lower_hz, sweep.upper_hz)
        self._last_rate = None
        noisy = self._noise.enabled
        f_lo, f_hi = sweep.lower_hz, sweep.upper_hz
        detuning: Any = self._op.coefficients.delta0
        if n == 0 or not (noisy or self._perturbed or shift is not None):
            sensed = np.full(n, self._t_base)
        else:
            ks = np.arange(self._k, self._k + n, dtype=np.int64)
            self._k += n
            if noisy:
                assert self._stream is not None
                dvs, dvd, tn = self._stream.take(n)
            else:
                dvs = dvd = tn = np.zeros(n)
            temp = self._t_base + self._temperature.temperature_rate_k_per_s * (
                (ks - self._t_k0) / self._fs
            )
            sensed = _via_celsius(temp + tn) if sensed_k is None else sensed_k
            if self._perturbed or shift is not None:
                f_lo, f_hi, detuning = self._perturbed_pairs(
                    rate, dvs, dvd, temp, f_lo, f_hi, shift
                )
        if n == 0 or not noisy:
            lo, hi, whirl = f_lo, f_hi, base
        else:
            from scipy.signal import lfilter  # lazily: a slow import the nodes never need

            w = self._draw(n)
            if self._sig is None:
                self._sig = (float(f_lo[0]), float(f_hi[0]))
            phi = self._phi
            c_lo, c_hi = self._noise_gain
            x = np.empty((n, 4))
            x[:, 0] = self._gain * f_lo
            x[:, 1] = self._gain * f_hi
            x[:, 2] = c_lo * w[:, 0]
            x[:, 3] = c_hi * w[:, 1]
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
            # At rest: +1 where the lower mode is the sense mode, -1 where the drive mode.
            nz = np.where(base == 0, np.where(detuning >= -self._detuning_band, 1, -1), base)
            whirl = np.where(swapped, -nz, nz).astype(np.int8)
        est, ok = self._estimator.estimate_at(lo, hi, whirl, sensed)
        return Measurement(
            rate_rad_s=rate,
            lower_hz=np.asarray(lo, dtype=float),
            upper_hz=np.asarray(hi, dtype=float),
            whirl=np.asarray(whirl, dtype=np.int8),
            rate_estimate_rad_s=np.asarray(est, dtype=float),
            valid=np.asarray(ok, dtype=bool),
            rate_variance=np.asarray(var, dtype=float),
            clamped=clamped,
            temperature_k=np.asarray(sensed, dtype=float),
        )

    def _perturbed_pairs(
        self,
        rate: NDArray[np.float64],
        dvs: NDArray[np.float64],
        dvd: NDArray[np.float64],
        temp: NDArray[np.float64],
        f_lo: NDArray[np.float64],
        f_hi: NDArray[np.float64],
        shift: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``_perturbed_pair`` over arrays, the same operations (bit for bit); with the
        detuning m_p k_q - m_q k_p of each sample."""
        from scipy.signal import lfilter

        a_pv, a_pt, a_qv, a_qt = self._dk
        dt = temp - self._thermal.reference_temperature_k
        dkp = a_pv * dvs + a_pt * dt
        dkq0 = a_qv * dvd + a_qt * dt
        if shift is not None:
            dkp = dkp + shift[0]
            dkq0 = dkq0 + shift[1]
        kp0, kq0 = self._k0
        kp = kp0 + dkp
        c = self._op.coefficients
        if self._track_gain is not None:
            m0 = (c.m_p * (kq0 + dkq0) - c.m_q * kp) - c.delta0
            b0, pole = self._track_gain
            y = lfilter([b0], [1.0, -pole], m0, zi=[pole * self._track])[0]
            track = np.concatenate([[self._track], y[:-1]])
            self._track = float(y[-1])
        else:
            track = np.zeros_like(dkq0)
        dkq = dkq0 + a_qv * track
        kq = kq0 + dkq
        detuning = c.delta0 + (c.m_p * dkq - c.m_q * dkp)
        sweep = frequencies_from_coefficients(
            coefficients_at(self._op, k_p=kp, k_q=kq),  # type: ignore[arg-type]
            self._op.time_ref_s,
            rate,
        )
        ok = sweep.stable
        lo, hi = np.where(ok, sweep.lower_hz, f_lo), np.where(ok, sweep.upper_hz, f_hi)
        return lo, hi, np.asarray(detuning, dtype=float)


def _check_acceleration(acceleration_m_s2: ArrayLike | None) -> tuple[float, float, float] | None:
    """A constant specific force as three finite floats (x, y, z), or None."""
    if acceleration_m_s2 is None:
        return None
    a = np.asarray(acceleration_m_s2, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ParameterError(
            f"acceleration_m_s2={np.asarray(acceleration_m_s2).tolist()!r}; allowed: three "
            "finite components (x, y, z) in m/s^2, or none"
        )
    return float(a[0]), float(a[1]), float(a[2])


def _acceleration_rows(acceleration_m_s2: ArrayLike, n: int) -> NDArray[np.float64]:
    """Per-sample specific forces as an (n, 3) array: one row per sample, or one for all."""
    a = np.asarray(acceleration_m_s2, dtype=float)
    if a.shape == (3,):
        a = np.broadcast_to(a, (n, 3))
    if a.shape != (n, 3):
        raise ParameterError(
            f"acceleration_m_s2 has shape {a.shape}; allowed: ({n}, 3) or (3,) in m/s^2"
        )
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].flat[0]
        raise ParameterError(f"acceleration_m_s2 holds {bad!r}; allowed: finite m/s^2")
    return a
