"""The estimate's mean near zero rate: split noise rectified by the split's magnitude.

The estimator reads a rate's magnitude from the split and its sign from the whirl, so near
zero rate it rectifies whatever opens a split without a rate. Two regimes, each in closed form:

* **Near mode matching** the split at rate Omega is sqrt(s0^2 + (S Omega)^2), with S the
  matched slope |G| / (2 pi sqrt(m_p m_q)) (Hz per rad/s) and s0 the rest split that the
  bias references' noise opens sample by sample (the modes move with the actual voltages, the
  estimator inverts with the nominal ones). s0 = |d|, d the signed detuning, Gaussian of zero
  mean and standard deviation sigma (``rest_split_std_hz``). The trackers' noise n enters
  linearly (a swap flips the whirl with the order, so the estimate is (split + n) / S with the
  rate's sign) and drops out of the mean, whatever its density and the tracker bandwidth:

      E[estimate] - Omega = sign(Omega) (E sqrt(d^2 + x^2) - x) / S,   x = S |Omega|,
      E sqrt(d^2 + x^2) = x^2 / (2 sigma sqrt(2 pi)) e^a (K0(a) + K1(a)),  a = x^2 / (4 sigma^2)

  (modified Bessel functions), which tends to sigma sqrt(2 / pi) as x -> 0: a step of
  +/- sigma sqrt(2 / pi) / S across zero (``rest_rectification_rad_s``), odd in the rate, and
  sigma^2 / (2 S^2 |Omega|) beyond. At exactly zero rate the whirl says which mode is lower
  (``FmGyroSimulator``), so the estimate there is d / S, linear in the detuning: mean 0.
* **Mismatched** (rest split s_r well above the noise) the split grows as
  s_r + beta Omega^2, beta = S^2 / (2 s_r), and the estimator reads a split noise n of
  standard deviation sigma_n as |Omega| = sqrt(max(n, 0) / beta) (a split below the rest one
  is read as 0, ``estimation._floored``): a step of
  2^(-3/4) Gamma(3/4) / sqrt(pi) sqrt(sigma_n / beta) across zero
  (``dead_band_rectification_rad_s``).

sigma per sample: each reference's white noise at the sample rate (density sqrt(fs / 2)),
its 1/f processes (stationary) and its random walk (variance growing with the elapsed time),
each through df/dV of its mode, the two references independent (or one, shared). With
``mode_match_tracking`` the loop's residual detuning (1 - z^-1) / (1 - p z^-1) of it,
p = exp(-2 pi B_loop / fs): white variance x 2 / (2 - g), a Gauss-Markov process of pole a
x (1 - 2 g a / (1 - p a) + g^2 (1 + p a) / ((1 - p^2)(1 - p a))), the random walk's step
variance / (1 - p^2), g = 1 - p. Temperature offsets, ramps and accelerations, which move the
rest split deterministically, are not in sigma.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import gamma, k0e, k1e

from ..model.modes import Direction
from ..model.reduced import OperatingPoint
from ..model.sensitivity import mode_errors
from ..model.thermal import SILICON, ThermalProperties
from .errors import build_error_model
from .estimation import split_std_hz
from .noise import NoiseSettings
from .temperature import TemperatureSettings

__all__ = [
    "DEAD_BAND_FACTOR",
    "dead_band_rectification_rad_s",
    "matched_slope_hz_per_rad_s",
    "near_zero_bias_rad_s",
    "rest_rectification_rad_s",
    "rest_split_std_hz",
    "zero_rate_rectification_rad_s",
]

# E[max(n, 0)^(1/2)] / sigma^(1/2) for a standard normal n.
DEAD_BAND_FACTOR = 2.0**-0.75 * float(gamma(0.75)) / math.sqrt(math.pi)
# Rest splits within this many split-noise deviations count as matched.
_MATCHED_SIGMAS = 6.0


def matched_slope_hz_per_rad_s(op: OperatingPoint) -> float:
    """S = |G| / (2 pi sqrt(m_p m_q)): the split per rad/s at mode matching."""
    c = op.coefficients
    return abs(c.g) / (2.0 * math.pi * math.sqrt(c.m_p * c.m_q))


def rest_split_std_hz(
    op: OperatingPoint,
    noise: NoiseSettings,
    *,
    thermal: ThermalProperties = SILICON,
    temperature: TemperatureSettings | None = None,
    sample_rate_hz: float = 200.0,
    elapsed_s: float = 0.0,
) -> float:
    """Standard deviation (Hz) of the signed rest split the bias references open per sample.

    ``elapsed_s``: time since the simulator started (the references' random walk starts at
    0); without ``mode_match_tracking`` its variance grows with it, with the loop it does not.
    0 for the ideal sensor or without bias-reference noise.
    """
    temperature = temperature if temperature is not None else TemperatureSettings()
    em = build_error_model(op, noise, thermal, temperature, sample_rate_hz)
    if not em.voltage_noise:
        return 0.0
    df_s = mode_errors(op, Direction.SENSE, thermal).df_dv_hz_per_v
    df_d = mode_errors(op, Direction.DRIVE, thermal).df_dv_hz_per_v
    gain2 = (df_d - df_s) ** 2 if noise.bias_reference_shared else df_d**2 + df_s**2
    white = em.white_step_v**2
    step = em.drift_step_v**2
    q = em.flicker_variance_v2 if noise.bias_flicker_v > 0 else 0.0
    a = em.flicker_poles()
    if not em.tracking:
        samples = math.floor(elapsed_s * sample_rate_hz) + 1
        var = white + a.size * q + step * samples
    else:
        bw = temperature.mode_match_tracking_bandwidth_hz
        p = math.exp(-2.0 * math.pi * bw / sample_rate_hz)
        g = 1.0 - p
        markov = (
            1.0
            - 2.0 * g * a / (1.0 - p * a)
            + g * g * (1.0 + p * a) / ((1.0 - p * p) * (1.0 - p * a))
        )
        var = white * 2.0 / (2.0 - g) + step / (1.0 - p * p) + q * float(np.sum(markov))
    return math.sqrt(gain2 * var)


def rest_rectification_rad_s(sigma_hz: float, slope_hz_per_rad_s: float) -> float:
    """sigma sqrt(2 / pi) / S: the mean |estimate| as the rate tends to zero, near matching."""
    return sigma_hz * math.sqrt(2.0 / math.pi) / slope_hz_per_rad_s


def near_zero_bias_rad_s(
    rate_rad_s: ArrayLike, sigma_hz: float, slope_hz_per_rad_s: float
) -> NDArray[np.float64]:
    """E[estimate] - rate near mode matching (the module's Bessel form), 0 at exactly 0."""
    r = np.asarray(rate_rad_s, dtype=float)
    x = slope_hz_per_rad_s * np.abs(r)
    if sigma_hz == 0.0:
        return np.zeros_like(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = x * x / (4.0 * sigma_hz * sigma_hz)
        mean = x * x / (2.0 * sigma_hz * math.sqrt(2.0 * math.pi)) * (k0e(a) + k1e(a))
        # Far from zero the Bessel form loses digits to cancellation: its expansion instead.
        far = sigma_hz * sigma_hz / (2.0 * np.where(x > 0, x, 1.0))
        excess = np.where(a > 1e4, far, mean - x)
    return np.asarray(np.where(r == 0, 0.0, np.sign(r) * excess / slope_hz_per_rad_s))


def dead_band_rectification_rad_s(
    rest_split_hz: float, sigma_hz: float, slope_hz_per_rad_s: float
) -> float:
    """2^(-3/4) Gamma(3/4) / sqrt(pi) sqrt(sigma / beta), beta = S^2 / (2 s_rest): the mean
    |estimate| as the rate tends to zero at a mismatched point."""
    beta = slope_hz_per_rad_s**2 / (2.0 * rest_split_hz)
    return DEAD_BAND_FACTOR * math.sqrt(sigma_hz / beta)


def zero_rate_rectification_rad_s(
    op: OperatingPoint,
    noise: NoiseSettings,
    *,
    thermal: ThermalProperties = SILICON,
    temperature: TemperatureSettings | None = None,
    sample_rate_hz: float = 200.0,
) -> float:
    """The step of E[estimate] across zero rate (rad/s; +value just above, -value below).

    Near matching (rest split within six split-noise deviations) the detuning's
    ``rest_rectification_rad_s``; mismatched, ``dead_band_rectification_rad_s`` of the
    trackers' and the detuning's noise together. At the start (elapsed time 0).
    """
    from ..model.gyroscopic import frequency_pair_scalar

    s = matched_slope_hz_per_rad_s(op)
    sigma_d = rest_split_std_hz(
        op, noise, thermal=thermal, temperature=temperature, sample_rate_hz=sample_rate_hz
    )
    t = temperature if temperature is not None else TemperatureSettings()
    sigma_n = split_std_hz(op, noise, t.temperature_k, sample_rate_hz)
    c = op.coefficients
    rest = frequency_pair_scalar(c, op.time_ref_s, 0.0, c.k_p, c.k_q)
    rest_hz = 0.0 if rest is None else rest[1] - rest[0]
    if rest_hz <= _MATCHED_SIGMAS * math.hypot(sigma_n, sigma_d):
        return rest_rectification_rad_s(sigma_d, s)
    return dead_band_rectification_rad_s(rest_hz, math.hypot(sigma_n, sigma_d), s)
