"""Unit quaternions as numpy arrays ``[w, x, y, z]`` (Hamilton, body to world), vectorised.

The attitude ``q`` of a body maps body-frame vectors into the world frame (ENU, REP 103),
``v_world = q v_body q*``: the convention of ``sensor_msgs/Imu.orientation`` and of the
Fusion AHRS (``imufusion``) in its ENU convention. Every function takes arrays of shape
``(..., 4)`` (and ``(..., 3)`` for vectors) and broadcasts.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "IDENTITY",
    "conjugate",
    "from_rotation_vector",
    "multiply",
    "normalise",
    "rotate",
    "rotate_inverse",
    "yaw_rad",
]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

Array = NDArray[np.float64]


def multiply(p: ArrayLike, q: ArrayLike) -> Array:
    """The Hamilton product ``p q``."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        axis=-1,
    )


def conjugate(q: ArrayLike) -> Array:
    """The inverse of a unit quaternion."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def normalise(q: ArrayLike) -> Array:
    """``q`` scaled to unit norm, with ``w >= 0`` (the same rotation)."""
    a = np.asarray(q, dtype=float)
    unit = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(unit[..., :1] < 0.0, -unit, unit)


def from_rotation_vector(v_rad: ArrayLike) -> Array:
    """The rotation by ``|v|`` about ``v / |v|`` (the exponential map)."""
    v = np.asarray(v_rad, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(a/2)/a -> 1/2 as a -> 0; np.sinc(x) = sin(pi x) / (pi x).
    scale = 0.5 * np.sinc(half / np.pi)
    return np.concatenate((np.cos(half), v * scale), axis=-1)


def rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """``q v q*``: a body-frame vector in the world frame."""
    a = np.asarray(q, dtype=float)
    vec = np.asarray(v, dtype=float)
    w = a[..., :1]
    u = a[..., 1:]
    t = 2.0 * np.cross(u, vec)
    return np.asarray(vec + w * t + np.cross(u, t))


def rotate_inverse(q: ArrayLike, v: ArrayLike) -> Array:
    """``q* v q``: a world-frame vector in the body frame."""
    return rotate(conjugate(q), v)


def yaw_rad(q: ArrayLike) -> Array:
    """The heading: yaw of the ZYX (yaw, pitch, roll) angles, in (-pi, pi]."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.asarray(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
