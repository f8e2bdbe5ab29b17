"""What a truth input applies to the sensor (ROS-free).

gyro_sim takes the body's angular velocity from a truth source (``input`` = ``imu`` or
``odometry``) as a vector in the sensor frame; the gyroscope measures its components on the
sensitive axes. ``spin_rate_applied`` carries what the model applied there (clamped to the
device's range) and 0 on the axes the device does not measure, so a bag's truth is the rate
the sensor was given, not the body's full motion. Both functions take the axes as a string of
axis names (``"x"``, ``"z"``), so a sensor measuring several axes is the same call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..interfaces import AXES

__all__ = ["applied_vector", "finite", "rates_on_axes"]

Vector3 = tuple[float, float, float]


def _indices(axes: str) -> list[int]:
    return [AXES.index(a) for a in axes]


def rates_on_axes(rate_xyz: Sequence[float], axes: str) -> tuple[float, ...]:
    """The components of a sensor-frame rate vector (rad/s) on ``axes``, in their order."""
    return tuple(float(rate_xyz[i]) for i in _indices(axes))


def applied_vector(applied_rad_s: Sequence[float], axes: str) -> Vector3:
    """The rate vector of ``spin_rate_applied``: the applied rates on ``axes``, 0 elsewhere."""
    out = [0.0, 0.0, 0.0]
    for i, value in zip(_indices(axes), applied_rad_s, strict=True):
        out[i] = float(value)
    return out[0], out[1], out[2]


def finite(*vectors: Sequence[float] | None) -> bool:
    """Every component of every given vector is finite (None: a vector the input lacks)."""
    return all(math.isfinite(v) for vec in vectors if vec is not None for v in vec)
