"""The attitude filter: the Fusion AHRS (``imufusion``) on gyro and accelerometer samples.

``imufusion.Ahrs`` takes the gyro in deg/s and the accelerometer in g; this wrapper takes SI
(rad/s, m/s^2) and returns the attitude as ``[w, x, y, z]``, body to world, in the ENU
convention (REP 103, the same as ``sensor_msgs/Imu.orientation``). Without a magnetometer
the filter corrects tilt from the accelerometer and integrates heading from the gyro alone:
its heading error is the gyro's integrated error about the vertical.

The filter's start: ``align`` sets a known attitude and skips Fusion's start-up (a gain that
ramps from 10 to ``gain`` over 3 s, to level from the accelerometer); without it the filter
starts at the identity and runs that start-up.

``imufusion`` is imported on first use, so the package imports without it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.errors import CberbError, ParameterError
from .trajectory import STANDARD_GRAVITY_M_S2

__all__ = ["DEFAULT_GAIN", "AttitudeFilter", "FilterUnavailable", "run_filter"]

DEFAULT_GAIN = 0.5  # Fusion's default, its suggestion for most applications
_DEG_PER_RAD = 180.0 / math.pi

Array = NDArray[np.float64]


class FilterUnavailable(CberbError, RuntimeError):
    """``imufusion`` (the Fusion AHRS) is not installed."""


def _imufusion() -> Any:
    try:
        import imufusion
    except ImportError as exc:
        raise FilterUnavailable(
            f"the attitude filter needs imufusion (pip install imufusion): {exc}"
        ) from None
    return imufusion


class AttitudeFilter:
    """One Fusion AHRS without a magnetometer, SI in and out.

    Args:
        sample_rate_hz: the nominal sample rate, Hz (Fusion's start-up ramp uses it).
        gain: the accelerometer feedback gain, 1/s (Fusion's ``gain``; 0: gyro only).
    """

    def __init__(self, sample_rate_hz: float, *, gain: float = DEFAULT_GAIN) -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
            raise ParameterError(f"sample_rate_hz={sample_rate_hz!r}; allowed: a rate > 0 Hz")
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ParameterError(f"gain={gain!r}; allowed: a finite number >= 0")
        fusion = _imufusion()
        self.sample_rate_hz = float(sample_rate_hz)
        self.gain = float(gain)
        self._ahrs = fusion.Ahrs()
        self._ahrs.set_settings(
            fusion.AhrsSettings(
                sample_rate=self.sample_rate_hz, convention=fusion.CONVENTION_ENU, gain=self.gain
            )
        )

    def align(self, orientation: ArrayLike) -> None:
        """Start from a known attitude [w, x, y, z] (and skip Fusion's start-up ramp)."""
        q = np.asarray(orientation, dtype=float).reshape(4)
        norm = float(np.linalg.norm(q))
        if not (math.isfinite(norm) and norm > 0.0):
            raise ParameterError(f"orientation={q.tolist()!r}; allowed: a finite quaternion")
        self._ahrs.set_quaternion(q / norm)
        self._ahrs.skip_startup()

    def update(self, gyro_rad_s: ArrayLike, accel_m_s2: ArrayLike, dt_s: float) -> Array:
        """One step: gyro (3,) rad/s, specific force (3,) m/s^2 (zeros: none), ``dt_s`` s."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ParameterError(f"dt_s={dt_s!r}; allowed: a finite time step > 0 s")
        gyro = np.asarray(gyro_rad_s, dtype=float).reshape(3) * _DEG_PER_RAD
        accel = np.asarray(accel_m_s2, dtype=float).reshape(3) / STANDARD_GRAVITY_M_S2
        self._ahrs.set_sample_period(dt_s)
        self._ahrs.update_no_magnetometer(gyro, accel)
        return self.orientation

    @property
    def orientation(self) -> Array:
        """The attitude now, [w, x, y, z], body to world (ENU)."""
        return np.asarray(self._ahrs.get_quaternion(), dtype=float)


def run_filter(
    gyro_rad_s: ArrayLike,
    accel_m_s2: ArrayLike,
    time_s: ArrayLike,
    *,
    gain: float = DEFAULT_GAIN,
    initial: ArrayLike | None = None,
) -> Array:
    """The filter over a record: attitude (N, 4) after each of N samples at ``time_s``.

    The first sample's time step is the median step of the record. ``initial`` aligns the
    filter (see ``AttitudeFilter.align``); None runs Fusion's start-up from the identity.
    """
    gyro = np.asarray(gyro_rad_s, dtype=float).reshape(-1, 3)
    accel = np.asarray(accel_m_s2, dtype=float).reshape(-1, 3)
    t = np.asarray(time_s, dtype=float).reshape(-1)
    if not (gyro.shape[0] == accel.shape[0] == t.size) or t.size < 2:
        raise ParameterError(
            f"gyro {gyro.shape}, accel {accel.shape}, time {t.shape}; allowed: N >= 2 samples "
            "of each"
        )
    steps = np.diff(t)
    nominal = float(np.median(steps))
    f = AttitudeFilter(1.0 / nominal, gain=gain)
    if initial is not None:
        f.align(initial)
    out = np.empty((t.size, 4))
    dts = np.concatenate(([nominal], steps))
    for k in range(t.size):  # the filter is recursive: one call per sample
        out[k] = f.update(gyro[k], accel[k], float(dts[k]))
    return out
