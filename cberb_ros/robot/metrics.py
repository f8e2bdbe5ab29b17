"""Attitude error against truth: heading, tilt and the whole attitude, in time and summed up.

For an estimate ``q_est`` and the truth ``q_true`` (both body to world), the world-frame
error rotation is ``e = q_est q_true*``. Its twist about the world vertical is the heading
error (the angle ``2 atan2(e_z, e_w)``, wrapped to (-pi, pi]); the tilt error is the angle
between the estimated and the true vertical in the body frame (what the accelerometer
corrects); the attitude error is the angle of ``e`` itself. These are well defined at any
attitude (a yaw difference of Euler angles is not, near +-90 deg of pitch).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from ..model.errors import ParameterError
from .quaternion import conjugate, multiply, rotate_inverse

__all__ = ["AttitudeErrors", "ErrorSummary", "attitude_errors", "interpolate_attitude", "summarise"]

Array = NDArray[np.float64]
_UP = np.array([0.0, 0.0, 1.0])


class AttitudeErrors(NamedTuple):
    """Errors at each sample, rad."""

    time_s: Array
    heading_rad: Array  # signed, (-pi, pi]
    tilt_rad: Array  # >= 0
    attitude_rad: Array  # >= 0


@dataclass(frozen=True)
class ErrorSummary:
    """The errors of one chain over a run, rad (``as_dict`` is its JSON)."""

    samples: int
    duration_s: float
    heading_rms_rad: float
    heading_final_rad: float
    heading_max_abs_rad: float
    tilt_rms_rad: float
    tilt_final_rad: float
    tilt_max_rad: float
    attitude_rms_rad: float
    attitude_final_rad: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def attitude_errors(time_s: ArrayLike, estimate: ArrayLike, truth: ArrayLike) -> AttitudeErrors:
    """The errors of an estimate (N, 4) against the truth (N, 4) at the same times (N,)."""
    t = np.asarray(time_s, dtype=float).reshape(-1)
    q_est = np.asarray(estimate, dtype=float).reshape(-1, 4)
    q_true = np.asarray(truth, dtype=float).reshape(-1, 4)
    if not (t.size == q_est.shape[0] == q_true.shape[0]):
        raise ParameterError(
            f"time {t.shape}, estimate {q_est.shape}, truth {q_true.shape}; allowed: one "
            "attitude of each per time"
        )
    e = multiply(q_est, conjugate(q_true))
    e = np.where(e[:, :1] < 0.0, -e, e)  # the shorter way round
    heading = 2.0 * np.arctan2(e[:, 3], e[:, 0])
    heading = (heading + np.pi) % (2.0 * np.pi) - np.pi
    attitude = 2.0 * np.arctan2(np.linalg.norm(e[:, 1:], axis=1), e[:, 0])
    up_est = rotate_inverse(q_est, _UP)
    up_true = rotate_inverse(q_true, _UP)
    tilt = np.arctan2(
        np.linalg.norm(np.cross(up_est, up_true), axis=1), np.sum(up_est * up_true, axis=1)
    )
    return AttitudeErrors(t, heading, tilt, attitude)


def summarise(errors: AttitudeErrors) -> ErrorSummary:
    """RMS, final and largest errors of a run."""
    n = int(errors.time_s.size)
    if n == 0:
        raise ParameterError("no samples to summarise; allowed: at least one")

    def rms(x: Array) -> float:
        return float(math.sqrt(float(np.mean(np.square(x)))))

    return ErrorSummary(
        samples=n,
        duration_s=float(errors.time_s[-1] - errors.time_s[0]),
        heading_rms_rad=rms(errors.heading_rad),
        heading_final_rad=float(errors.heading_rad[-1]),
        heading_max_abs_rad=float(np.max(np.abs(errors.heading_rad))),
        tilt_rms_rad=rms(errors.tilt_rad),
        tilt_final_rad=float(errors.tilt_rad[-1]),
        tilt_max_rad=float(np.max(errors.tilt_rad)),
        attitude_rms_rad=rms(errors.attitude_rad),
        attitude_final_rad=float(errors.attitude_rad[-1]),
    )


def interpolate_attitude(time_s: ArrayLike, ref_time_s: ArrayLike, ref: ArrayLike) -> Array:
    """The reference attitudes (M, 4) at ``time_s`` by slerp (times within the reference)."""
    t = np.asarray(time_s, dtype=float).reshape(-1)
    rt = np.asarray(ref_time_s, dtype=float).reshape(-1)
    q = np.asarray(ref, dtype=float).reshape(-1, 4)
    if rt.size < 2 or np.any(np.diff(rt) <= 0.0):
        raise ParameterError("reference times: allowed: at least two, strictly increasing")
    if t.size and (t.min() < rt[0] or t.max() > rt[-1]):
        raise ParameterError(
            f"times {t.min():g} to {t.max():g} s; allowed: within the reference, "
            f"{rt[0]:g} to {rt[-1]:g} s"
        )
    slerp = Slerp(rt, Rotation.from_quat(q[:, [1, 2, 3, 0]]))
    xyzw = slerp(t).as_quat()
    out = np.asarray(xyzw[:, [3, 0, 1, 2]], dtype=float)
    return np.where(out[:, :1] < 0.0, -out, out)
