"""A Gaussian gyroscope as gz-sensors models one: white noise, a turn-on bias, a dynamic bias.

gz-sensors (``GaussianNoiseModel``, applied per axis by ``ImuSensor``) gives each axis

* a bias drawn once at load: ``b ~ N(bias_mean, bias_stddev)`` (exactly ``bias_mean`` when
  ``bias_stddev`` is 0), then negated with probability 1/2;
* at every sample with a time step ``dt > 0`` (the first sample has ``dt = 0``), when both
  ``dynamic_bias_stddev`` (sigma_b) and ``dynamic_bias_correlation_time`` (tau) are > 0, a
  first-order Gauss-Markov step of that same bias,
  ``b <- exp(-dt / tau) b + N(0, sigma_b^2 tau / 2 (1 - exp(-2 dt / tau)))``; its stationary
  standard deviation is ``sigma_b sqrt(tau / 2)``, and the turn-on bias decays in it with
  the correlation time (gz-sensors keeps one bias state);
* the output ``rate + b + N(0, stddev)``: white noise of ``stddev`` per sample.

The white noise of ``stddev`` per sample at a rate fs has the angle random walk
``N = stddev / sqrt(fs)`` (rad/s/sqrt(Hz)), so ``stddev_for_arw`` gives the stddev that
matches a gyroscope of density N (the CBERB budget's) at a sample rate. The quantisation
(``precision``) and the white noise's ``mean`` of gz-sensors are not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from ..model.errors import ParameterError

__all__ = [
    "ADIS16448_BIAS",
    "GaussianGyro",
    "GaussianGyroNoise",
    "stddev_for_arw",
]

Array = NDArray[np.float64]


def stddev_for_arw(arw_rad_s_per_sqrt_hz: float, sample_rate_hz: float) -> float:
    """Per-sample stddev of white noise with this angle random walk: ``N sqrt(fs)``, rad/s."""
    if not (math.isfinite(arw_rad_s_per_sqrt_hz) and arw_rad_s_per_sqrt_hz >= 0.0):
        raise ParameterError(
            f"arw={arw_rad_s_per_sqrt_hz!r} rad/s/sqrt(Hz); allowed: a finite number >= 0"
        )
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
        raise ParameterError(f"sample_rate_hz={sample_rate_hz!r}; allowed: a finite rate > 0 Hz")
    return arw_rad_s_per_sqrt_hz * math.sqrt(sample_rate_hz)


@dataclass(frozen=True)
class GaussianGyroNoise:
    """The gz-sensors noise of one gyro axis (the same for all three), SI.

    Attributes:
        stddev_rad_s: white noise per sample, rad/s.
        bias_mean_rad_s: mean of the turn-on bias, rad/s.
        bias_stddev_rad_s: spread of the turn-on bias, rad/s.
        dynamic_bias_stddev_rad_s_per_sqrt_s: sigma_b of the Gauss-Markov bias, rad/s/sqrt(s).
        dynamic_bias_correlation_time_s: tau of the Gauss-Markov bias, s (0: no dynamic bias).
    """

    stddev_rad_s: float = 0.0
    bias_mean_rad_s: float = 0.0
    bias_stddev_rad_s: float = 0.0
    dynamic_bias_stddev_rad_s_per_sqrt_s: float = 0.0
    dynamic_bias_correlation_time_s: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "stddev_rad_s",
            "bias_stddev_rad_s",
            "dynamic_bias_stddev_rad_s_per_sqrt_s",
            "dynamic_bias_correlation_time_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f"{name}={value!r}; allowed: a finite number >= 0")
        if not math.isfinite(self.bias_mean_rad_s):
            raise ParameterError(f"bias_mean_rad_s={self.bias_mean_rad_s!r}; allowed: finite")

    @property
    def dynamic(self) -> bool:
        """True when the Gauss-Markov bias runs (both sigma_b and tau > 0)."""
        return (
            self.dynamic_bias_stddev_rad_s_per_sqrt_s > 0.0
            and self.dynamic_bias_correlation_time_s > 0.0
        )

    @property
    def dynamic_bias_stationary_stddev_rad_s(self) -> float:
        """The Gauss-Markov bias's stationary spread, ``sigma_b sqrt(tau / 2)``, rad/s."""
        if not self.dynamic:
            return 0.0
        return self.dynamic_bias_stddev_rad_s_per_sqrt_s * math.sqrt(
            self.dynamic_bias_correlation_time_s / 2.0
        )


# The gyroscope bias terms of gz-sensors' examples/imu_noise (an ADIS16448, values from
# RotorS): turn-on bias 0.5 deg/s (1 sigma), random walk 2 x 4 deg/h/sqrt(Hz) with a 1000 s
# correlation time. Its white noise is replaced by the CBERB gyroscope's (stddev_for_arw).
ADIS16448_BIAS = GaussianGyroNoise(
    bias_stddev_rad_s=math.radians(0.5),
    dynamic_bias_stddev_rad_s_per_sqrt_s=math.radians(2.0 * 4.0 / 3600.0),
    dynamic_bias_correlation_time_s=1000.0,
)


class GaussianGyro:
    """Three gyro axes with gz-sensors' Gaussian noise, one sample at a time or in blocks.

    Each sample draws six normals in one call (white noise x, y, z, then the Gauss-Markov
    steps x, y, z), so ``step`` and ``simulate`` give the same numbers for one seed.

    Args:
        noise: the noise of every axis.
        seed: seed of the random stream (None: fresh entropy).
    """

    def __init__(self, noise: GaussianGyroNoise, *, seed: int | None = 0) -> None:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ParameterError(f"seed={seed!r}; allowed: an integer >= 0 or None")
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        bias = np.empty(3)
        for i in range(3):  # per axis, in the order gz-sensors loads its noise models
            if noise.bias_stddev_rad_s > 0.0:
                b = float(self._rng.normal(noise.bias_mean_rad_s, noise.bias_stddev_rad_s))
            else:
                b = noise.bias_mean_rad_s
            bias[i] = -b if self._rng.uniform() < 0.5 else b
        self.turn_on_bias_rad_s: Array = bias.copy()
        self._bias = bias

    @property
    def bias_rad_s(self) -> Array:
        """The bias now (turn-on plus Gauss-Markov), rad/s per axis."""
        return self._bias.copy()

    def _gm(self, dt_s: Array) -> tuple[Array, Array]:
        """Pole and step stddev of the Gauss-Markov bias for each time step."""
        n = self.noise
        if not n.dynamic:
            return np.ones_like(dt_s), np.zeros_like(dt_s)
        tau = n.dynamic_bias_correlation_time_s
        sigma = n.dynamic_bias_stddev_rad_s_per_sqrt_s
        on = dt_s > 0.0
        phi = np.where(on, np.exp(-np.maximum(dt_s, 0.0) / tau), 1.0)
        step = np.where(
            on, np.sqrt(-(sigma**2) * tau / 2.0 * np.expm1(-2.0 * np.maximum(dt_s, 0.0) / tau)), 0.0
        )
        return phi, step

    def step(self, rate_rad_s: ArrayLike, dt_s: float) -> Array:
        """One measurement of the body rate (3,), rad/s; ``dt_s`` since the previous one."""
        rate = np.asarray(rate_rad_s, dtype=float).reshape(3)
        if not math.isfinite(dt_s):
            raise ParameterError(f"dt_s={dt_s!r}; allowed: a finite time step in s")
        w = self._rng.standard_normal((2, 3))
        phi, step = self._gm(np.array([dt_s]))
        if step[0] > 0.0:
            self._bias = phi[0] * self._bias + step[0] * w[1]
        return rate + self._bias + self.noise.stddev_rad_s * w[0]

    def simulate(self, rate_rad_s: ArrayLike, dt_s: ArrayLike) -> Array:
        """Measurements of a block of body rates (N, 3), rad/s, with their time steps (N,)."""
        rate = np.asarray(rate_rad_s, dtype=float).reshape(-1, 3)
        dt = np.broadcast_to(np.asarray(dt_s, dtype=float), (rate.shape[0],))
        if not np.all(np.isfinite(dt)):
            raise ParameterError("dt_s: allowed: finite time steps in s")
        w = self._rng.standard_normal((rate.shape[0], 2, 3))
        phi, step = self._gm(dt)
        bias = np.empty_like(rate)
        b = self._bias
        if not self.noise.dynamic:
            bias[:] = b
        elif rate.shape[0] and step[0] > 0.0 and np.all(dt == dt[0]):
            # One pole for the whole block: b_k = phi b_(k-1) + s w_k as a linear filter.
            bias, _ = lfilter(
                [1.0], [1.0, -phi[0]], step[0] * w[:, 1], axis=0, zi=phi[0] * b[None, :]
            )
            b = bias[-1]
        else:  # varying time steps (or a first sample with dt = 0)
            for k in range(rate.shape[0]):
                if step[k] > 0.0:
                    b = phi[k] * b + step[k] * w[k, 1]
                bias[k] = b
        self._bias = np.array(b, dtype=float)
        return rate + bias + self.noise.stddev_rad_s * w[:, 0]
