"""The physical error sources of the FM gyroscope, carried from their parameters to the modes.

Three kinds of source act on the sensor (``NoiseSettings`` and ``TemperatureSettings``):

* **Brownian (thermomechanical) frequency noise.** Each mode is a self-sustained oscillator
  at its carrier amplitude; its frequency carries the white noise
  S_f = f0 k_B T / (2 pi Q E_c) (``model.sensitivity.brownian_frequency_psd_hz2_per_hz``),
  independent between the modes. It adds to the tracker's readout noise, so each tracker
  has the white density sqrt(n_readout^2 + S_f). The lower tracker gets the mode that is
  lower at rest (the sense mode when the two are matched).
* **Bias-voltage noise and drift.** Each bias comes from a reference with white noise, a
  1/f part and a random walk. The 1/f part is streamed as eight first-order (Gauss-Markov)
  processes with correlation times a decade apart, 0.01 s to 1e5 s, of equal variance: the
  Allan deviation of their sum is flat within 3 % from 0.1 s to 1e4 s, and the variance is
  set so that the floor is ``bias_flicker_v``. The actual voltage moves the electrostatic
  stiffness of its mode (``dk/dV``), while the estimator inverts with the nominal one.
* **Temperature.** It moves Young's modulus and the dimensions (``model.thermal``), hence
  each mode's stiffness by ``dk/dT`` (first order, within 1e-6 of the re-solved device in
  frequency for a few kelvin). Electrostatic softening is not thermal, so the two modes'
  coefficients differ and the split moves.

The voltage noises do not depend on the rate, so they are generated a block at a time from
their own random stream (seeded from the simulator's seed) and read a sample at a time:
``FmGyroSimulator.step`` and ``simulate`` consume the same numbers whatever the split.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..model.modes import Direction
from ..model.reduced import OperatingPoint
from ..model.sensitivity import (
    brownian_frequency_psd_hz2_per_hz,
    check_amplitude,
    modal_mass_at_com_kg,
    mode_errors,
)
from ..model.thermal import SILICON, ThermalProperties
from .noise import NoiseSettings
from .temperature import TemperatureSettings

__all__ = [
    "FLICKER_TIMES_S",
    "ErrorModel",
    "ErrorStream",
    "brownian_psds",
    "build_error_model",
    "flicker_allan_variance",
    "gauss_markov_allan_variance",
    "tracker_densities",
]

# Correlation times of the 1/f approximation: a decade apart, 0.01 s to 1e5 s.
FLICKER_TIMES_S = tuple(10.0**k for k in range(-2, 6))
BLOCK = 1024  # samples of voltage noise generated at a time
# Columns of the error stream's normals: white (sense, drive), random walk (sense, drive),
# flicker processes (sense, then drive), temperature sensor.
_M = len(FLICKER_TIMES_S)
_COLUMNS = 4 + 2 * _M + 1


def gauss_markov_allan_variance(
    tau_s: NDArray[np.float64] | float, correlation_time_s: float, variance: float
) -> NDArray[np.float64]:
    """Allan variance of a first-order Gauss-Markov process (variance q, time T).

    sigma^2(tau) = q (T / tau)^2 (2 tau / T - 3 + 4 exp(-tau / T) - exp(-2 tau / T)).
    """
    x = np.asarray(tau_s, dtype=float) / correlation_time_s
    return np.asarray(variance * (2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2)


def flicker_allan_variance(
    tau_s: NDArray[np.float64] | float, variance: float
) -> NDArray[np.float64]:
    """Allan variance of the sum of the eight processes, each of variance ``variance``."""
    return np.asarray(sum(gauss_markov_allan_variance(tau_s, t, variance) for t in FLICKER_TIMES_S))


def _floor_per_unit_variance() -> float:
    """Mean Allan variance of the sum, per unit process variance, over its flat decades."""
    tau = np.logspace(math.log10(FLICKER_TIMES_S[1]), math.log10(FLICKER_TIMES_S[-2]), 601)
    return float(np.mean(flicker_allan_variance(tau, 1.0)))


FLICKER_FLOOR_PER_VARIANCE = _floor_per_unit_variance()


@dataclass(frozen=True)
class ErrorModel:
    """What the error sources do at one operating point and sample rate, computed once.

    Stiffness derivatives are of ``op.coefficients.k_p`` (sense) and ``k_q`` (drive).
    """

    op: OperatingPoint
    noise: NoiseSettings
    thermal: ThermalProperties
    temperature: TemperatureSettings
    sample_rate_hz: float
    sense_is_lower: bool
    brownian_lower_hz2_per_hz: float
    brownian_upper_hz2_per_hz: float
    dk_p_dv_per_v: float
    dk_q_dv_per_v: float
    dk_p_dt_per_k: float
    dk_q_dt_per_k: float

    @property
    def tracker_densities_hz_per_sqrt_hz(self) -> tuple[float, float]:
        """White frequency density of the (lower, upper) tracker: readout and Brownian."""
        return tracker_densities(self.op, self.noise, self.temperature.temperature_k)

    @property
    def voltage_noise(self) -> bool:
        """Any bias-reference noise on (and the sensor not ideal)."""
        n = self.noise
        return n.enabled and (
            n.bias_noise_v_per_sqrt_hz > 0 or n.bias_flicker_v > 0 or n.bias_drift_v_per_sqrt_s > 0
        )

    @property
    def temperature_offset_k(self) -> float:
        return self.temperature.temperature_k - self.thermal.reference_temperature_k

    @property
    def thermal_drift(self) -> bool:
        """The temperature moves the modes: away from the reference, ramped, or an input."""
        t = self.temperature
        return (
            self.temperature_offset_k != 0.0
            or t.temperature_rate_k_per_s != 0.0
            or t.temperature_input
        )

    @property
    def tracking(self) -> bool:
        return self.temperature.mode_match_tracking

    @property
    def perturbed(self) -> bool:
        """The modes move sample by sample (else the nominal frequencies hold)."""
        return self.voltage_noise or self.thermal_drift or self.tracking

    @property
    def white_step_v(self) -> float:
        """Per-sample standard deviation of the white bias noise (one-sided density, fs/2)."""
        return self.noise.bias_noise_v_per_sqrt_hz * math.sqrt(0.5 * self.sample_rate_hz)

    @property
    def drift_step_v(self) -> float:
        return self.noise.bias_drift_v_per_sqrt_s * math.sqrt(1.0 / self.sample_rate_hz)

    @property
    def flicker_variance_v2(self) -> float:
        """Variance of each of the eight 1/f processes that gives the Allan floor."""
        return self.noise.bias_flicker_v**2 / FLICKER_FLOOR_PER_VARIANCE

    def flicker_poles(self) -> NDArray[np.float64]:
        return np.exp(-1.0 / (self.sample_rate_hz * np.asarray(FLICKER_TIMES_S)))


@lru_cache(maxsize=64)
def brownian_psds(
    op: OperatingPoint, noise: NoiseSettings, temperature_k: float
) -> tuple[float, float]:
    """Brownian S_f (Hz^2/Hz) of the lower and upper trackers' modes; 0 where it is off.

    The lower tracker follows the mode that is lower at rest (sense when matched). No
    amplitude check here (``build_error_model`` refuses a bad one).
    """
    if not (noise.enabled and noise.thermomechanical_noise):
        return 0.0, 0.0
    out = {}
    for d, amplitude in (
        (Direction.SENSE, noise.amplitude_sense_m),
        (Direction.DRIVE, noise.amplitude_drive_m),
    ):
        f0 = float(op.uncoupled_frequencies_hz(d)[0])
        out[d] = (
            f0,
            brownian_frequency_psd_hz2_per_hz(
                f0, modal_mass_at_com_kg(op, d), op.quality_factor, temperature_k, amplitude
            ),
        )
    (fs, ss), (fd, sd) = out[Direction.SENSE], out[Direction.DRIVE]
    return (ss, sd) if fs <= fd else (sd, ss)


def tracker_densities(
    op: OperatingPoint, noise: NoiseSettings, temperature_k: float = 300.0
) -> tuple[float, float]:
    """White frequency density (Hz/sqrt(Hz)) of the lower and upper trackers: readout and
    Brownian together (exactly the readout's where the Brownian noise is off)."""
    n = noise.white_noise_hz_per_sqrt_hz
    lo, hi = brownian_psds(op, noise, temperature_k)
    return (math.sqrt(n * n + lo) if lo else n), (math.sqrt(n * n + hi) if hi else n)


@lru_cache(maxsize=64)
def build_error_model(
    op: OperatingPoint,
    noise: NoiseSettings,
    thermal: ThermalProperties = SILICON,
    temperature: TemperatureSettings | None = None,
    sample_rate_hz: float = 200.0,
) -> ErrorModel:
    """The error model of this configuration (cached).

    Raises:
        ParameterError: a carrier amplitude that, with the static deflection, comes within
            a third of the gap, or an operating point with more than one mode per direction
            while a source moves the modes (the per-sample model is the single-mode one).
    """
    temperature = temperature if temperature is not None else TemperatureSettings()
    sense = mode_errors(op, Direction.SENSE, thermal)
    drive = mode_errors(op, Direction.DRIVE, thermal)
    if noise.enabled and noise.thermomechanical_noise:
        check_amplitude(op, Direction.DRIVE, noise.amplitude_drive_m)
        check_amplitude(op, Direction.SENSE, noise.amplitude_sense_m)
    s_lower, s_upper = brownian_psds(op, noise, temperature.temperature_k)
    sense_lower = sense.frequency_hz <= drive.frequency_hz
    return ErrorModel(
        op=op,
        noise=noise,
        thermal=thermal,
        temperature=temperature,
        sample_rate_hz=float(sample_rate_hz),
        sense_is_lower=sense_lower,
        brownian_lower_hz2_per_hz=s_lower,
        brownian_upper_hz2_per_hz=s_upper,
        dk_p_dv_per_v=sense.dk_dv_per_v,
        dk_q_dv_per_v=drive.dk_dv_per_v,
        dk_p_dt_per_k=sense.dk_dt_per_k,
        dk_q_dt_per_k=drive.dk_dt_per_k,
    )


class ErrorStream:
    """Bias-voltage deviations (sense, drive; V) and temperature-sensor noise, per sample.

    Blocks of ``BLOCK`` samples are generated from their own random stream; ``retune``
    changes the model from the current sample on (the block is cut there and regenerated).

    Args:
        model: the error model.
        seed: the simulator's seed (None: fresh entropy); the stream is seeded from
            (seed, 1), so it is independent of the trackers' stream. A SeedSequence is the
            stream's own (a three-axis gyro's, ``three_axis.axis_seed``) and is used as is.
    """

    def __init__(self, model: ErrorModel, seed: int | np.random.SeedSequence | None) -> None:
        if isinstance(seed, np.random.SeedSequence):
            self._rng = np.random.default_rng(seed)
        else:
            self._rng = np.random.default_rng(None if seed is None else [seed, 1])
        self._model = model
        # State: random walk (2), flicker processes (2 M); flicker starts stationary.
        init = self._rng.standard_normal(2 * _M) * math.sqrt(model.flicker_variance_v2)
        self._state = np.concatenate([[0.0, 0.0], init])
        self._normals = np.empty((0, _COLUMNS))
        self._out: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] = (
            np.empty(0),
            np.empty(0),
            np.empty(0),
        )
        self._pos = 0
        # The first block now: a node pays the generation (and scipy's import) at start-up,
        # not in its first sample.
        self._refill()

    @property
    def model(self) -> ErrorModel:
        return self._model

    def _run(
        self, model: ErrorModel, state: NDArray[np.float64], w: NDArray[np.float64]
    ) -> tuple[tuple[NDArray[np.float64], ...], NDArray[np.float64]]:
        """Outputs for normals ``w`` from ``state``, and the state after them."""
        from scipy.signal import lfilter  # lazily: a slow import only noisy runs need

        n = w.shape[0]
        new = state.copy()
        white = model.white_step_v * w[:, 0:2]
        walk = np.empty((n, 2))
        for j in range(2):
            # State first: the cumulative sum adds in sample order, as a scalar loop would.
            walk[:, j] = np.cumsum(np.concatenate([[state[j]], model.drift_step_v * w[:, 2 + j]]))[
                1:
            ]
            new[j] = walk[-1, j] if n else state[j]
        flick = np.zeros((n, 2))
        if model.noise.bias_flicker_v > 0:
            poles = model.flicker_poles()
            gains = np.sqrt(1.0 - poles**2) * math.sqrt(model.flicker_variance_v2)
            for j in range(2):
                for i in range(_M):
                    col = 4 + j * _M + i
                    y = lfilter(
                        [1.0],
                        [1.0, -poles[i]],
                        gains[i] * w[:, col],
                        zi=[poles[i] * state[2 + j * _M + i]],
                    )[0]
                    flick[:, j] += y
                    new[2 + j * _M + i] = y[-1] if n else state[2 + j * _M + i]
        dv = white + walk + flick
        if model.noise.bias_reference_shared:
            dv[:, 1] = dv[:, 0]
        tsense = model.temperature.temperature_sensor_noise_k * w[:, -1]
        return (dv[:, 0], dv[:, 1], tsense), new

    def _refill(self) -> None:
        self._normals = self._rng.standard_normal((BLOCK, _COLUMNS))
        out, self._next_state = self._run(self._model, self._state, self._normals)
        self._out = (out[0], out[1], out[2])
        self._pos = 0

    def retune(self, model: ErrorModel) -> None:
        """Use ``model`` from the next sample on."""
        if model == self._model:
            return
        if self._pos < self._normals.shape[0]:
            # State at the cut, then the rest of the block under the new model.
            _, cut = self._run(self._model, self._state, self._normals[: self._pos])
            rest = self._normals[self._pos :]
            out, self._next_state = self._run(model, cut, rest)
            self._state, self._normals, self._pos = cut, rest, 0
            self._out = (out[0], out[1], out[2])
        self._model = model

    def next(self) -> tuple[float, float, float]:
        """(dV_sense, dV_drive, temperature-sensor noise) of the next sample."""
        if self._pos >= self._normals.shape[0]:
            if self._normals.shape[0]:
                self._state = self._next_state
            self._refill()
        i = self._pos
        self._pos += 1
        return float(self._out[0][i]), float(self._out[1][i]), float(self._out[2][i])

    def take(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The next ``n`` samples as arrays (the same numbers ``next`` would give)."""
        parts: list[tuple[NDArray[np.float64], ...]] = []
        left = n
        while left > 0:
            if self._pos >= self._normals.shape[0]:
                if self._normals.shape[0]:
                    self._state = self._next_state
                self._refill()
            k = min(left, self._normals.shape[0] - self._pos)
            a, b = self._pos, self._pos + k
            parts.append((self._out[0][a:b], self._out[1][a:b], self._out[2][a:b]))
            self._pos = b
            left -= k
        if not parts:
            return np.empty(0), np.empty(0), np.empty(0)
        return (
            np.concatenate([p[0] for p in parts]),
            np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]),
        )
