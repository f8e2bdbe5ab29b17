"""A rigid-body trajectory in closed form: attitude, body rate and specific force in time.

The body follows a script of segments. Each segment either holds the attitude or turns the
body by an angle about one fixed body axis (``x`` roll, ``y`` pitch, ``z`` yaw, REP 103:
x forward, y left, z up), with the raised-cosine rate

    theta(s)  = angle (s / T - sin(2 pi s / T) / (2 pi)),
    theta'(s) = angle / T (1 - cos(2 pi s / T))

over the segment's duration T: the rate and the angular acceleration are continuous and the
rate is zero at every segment boundary. The attitude inside a segment is
``q(t) = q_start exp(axis theta / 2)``, so the body angular velocity is exactly
``axis theta'`` (a rotation about a fixed body axis): the rate integrates to the attitude.

The specific force is what an accelerometer at the body origin reads (REP 145: +g up at
rest). The body moves at a constant speed along its own x axis, ``v_body = (speed, 0, 0)``,
so its world acceleration is ``q (omega x v_body) q*`` and the specific force in the body
frame is ``omega x v_body + q* (0, 0, g) q``. Speed 0 (the default) is a body turning in
place, as on a rate table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..interfaces import AXES
from ..model.errors import ParameterError
from .quaternion import IDENTITY, from_rotation_vector, multiply, rotate_inverse

__all__ = [
    "STANDARD_GRAVITY_M_S2",
    "STANDARD_SCRIPT",
    "Segment",
    "Trajectory",
    "TrajectoryState",
    "standard_trajectory",
]

STANDARD_GRAVITY_M_S2 = 9.80665

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Segment:
    """One stretch of the script: hold (``axis`` "") or turn ``angle_rad`` about a body axis.

    Attributes:
        duration_s: length of the stretch, s (> 0).
        axis: "x" (roll), "y" (pitch), "z" (yaw) or "" for a static stretch.
        angle_rad: the turn, rad (right-handed about the body axis); 0 with ``axis`` "".
        label: what the stretch is, for plots and reports.
    """

    duration_s: float
    axis: str = ""
    angle_rad: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise ParameterError(
                f"segment duration_s={self.duration_s!r}; allowed: a finite number > 0 s"
            )
        if self.axis not in ("", *AXES):
            raise ParameterError(f"segment axis={self.axis!r}; allowed: x, y, z or ''")
        if not math.isfinite(self.angle_rad) or (self.axis == "" and self.angle_rad != 0.0):
            raise ParameterError(
                f"segment angle_rad={self.angle_rad!r}; allowed: finite, 0 for a static stretch"
            )


class TrajectoryState(NamedTuple):
    """The body's state at an array of times (first axis: time)."""

    time_s: Array  # (N,)
    orientation: Array  # (N, 4) [w, x, y, z], body to world (ENU)
    angular_velocity_rad_s: Array  # (N, 3), body frame
    specific_force_m_s2: Array  # (N, 3), body frame, +g up at rest
    segment: NDArray[np.intp]  # (N,) index of the segment (len(script) after the end)


# The scripted sequence, as fractions of the whole duration: a static stretch, a left turn,
# a climb (pitch up, hold, level off), a roll out and back, a long right turn, a static end.
STANDARD_SCRIPT: tuple[tuple[float, str, float, str], ...] = (
    (0.15, "", 0.0, "static"),
    (0.10, "z", 90.0, "turn left 90 deg"),
    (0.05, "", 0.0, "straight"),
    (0.05, "y", -15.0, "pitch up 15 deg"),
    (0.10, "", 0.0, "climb"),
    (0.05, "y", 15.0, "level off"),
    (0.05, "x", 20.0, "roll 20 deg"),
    (0.05, "", 0.0, "banked"),
    (0.05, "x", -20.0, "roll back"),
    (0.15, "z", -180.0, "turn right 180 deg"),
    (0.20, "", 0.0, "static"),
)


class Trajectory:
    """A script of segments, evaluated in closed form at any times.

    Args:
        segments: the script, in order.
        speed_m_s: constant speed along the body x axis, m/s (0: turning in place).
        gravity_m_s2: magnitude of gravity, m/s^2.
        initial: attitude at t = 0, [w, x, y, z] (default identity: level, x east).

    After the last segment the body holds its final attitude.
    """

    def __init__(
        self,
        segments: tuple[Segment, ...] | list[Segment],
        *,
        speed_m_s: float = 0.0,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        initial: ArrayLike = IDENTITY,
    ) -> None:
        if not segments:
            raise ParameterError("a trajectory needs at least one segment")
        if not math.isfinite(speed_m_s):
            raise ParameterError(f"speed_m_s={speed_m_s!r}; allowed: a finite speed in m/s")
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 > 0.0):
            raise ParameterError(f"gravity_m_s2={gravity_m_s2!r}; allowed: > 0 m/s^2")
        self.segments = tuple(segments)
        self.speed_m_s = float(speed_m_s)
        self.gravity_m_s2 = float(gravity_m_s2)
        self._durations = np.array([s.duration_s for s in self.segments])
        self._starts = np.concatenate(([0.0], np.cumsum(self._durations)))
        self._starts[-1] = math.fsum(self._durations)
        self._axes = np.zeros((len(self.segments), 3))
        for i, s in enumerate(self.segments):
            if s.axis:
                self._axes[i, AXES.index(s.axis)] = 1.0
        self._angles = np.array([s.angle_rad for s in self.segments])
        q0 = np.asarray(initial, dtype=float)
        q0 = q0 / np.linalg.norm(q0)
        starts = [q0]
        for i in range(len(self.segments)):
            turn = from_rotation_vector(self._axes[i] * self._angles[i])
            starts.append(multiply(starts[-1], turn))
        self._q_starts = np.array(starts)

    @property
    def duration_s(self) -> float:
        """The length of the script, s."""
        return float(self._starts[-1])

    def at(self, time_s: ArrayLike) -> TrajectoryState:
        """The state at the given times, s (before 0: the initial attitude, at rest)."""
        t = np.atleast_1d(np.asarray(time_s, dtype=float))
        n_seg = len(self.segments)
        clipped = np.clip(t, 0.0, self.duration_s)
        idx = np.searchsorted(self._starts, clipped, side="right") - 1
        idx = np.minimum(idx, n_seg - 1)
        past = t >= self.duration_s
        local = clipped - self._starts[idx]
        period = self._durations[idx]
        phase = 2.0 * np.pi * local / period
        angle = self._angles[idx]
        theta = angle * (local / period - np.sin(phase) / (2.0 * np.pi))
        theta_dot = angle / period * (1.0 - np.cos(phase))
        theta = np.where(past, angle, theta)
        theta_dot = np.where(past | (t < 0.0), 0.0, theta_dot)
        axis = self._axes[idx]
        q = multiply(self._q_starts[idx], from_rotation_vector(axis * theta[:, None]))
        omega = axis * theta_dot[:, None]
        v_body = np.array([self.speed_m_s, 0.0, 0.0])
        up = np.array([0.0, 0.0, self.gravity_m_s2])
        force = np.cross(omega, v_body) + rotate_inverse(q, up)
        segment = np.where(past, n_seg, idx).astype(np.intp)
        return TrajectoryState(t, q, omega, force, segment)


def standard_trajectory(duration_s: float, *, speed_m_s: float = 0.0) -> Trajectory:
    """``STANDARD_SCRIPT`` laid over ``duration_s``: turns, a climb, a roll, static stretches."""
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ParameterError(f"duration_s={duration_s!r}; allowed: a finite number > 0 s")
    lengths = [fraction * duration_s for fraction, *_ in STANDARD_SCRIPT]
    # The last stretch takes what rounding left, so that the script lasts duration_s exactly.
    lengths[-1] = duration_s - math.fsum(lengths[:-1])
    segments = [
        Segment(length, axis, math.radians(angle_deg), label)
        for length, (_f, axis, angle_deg, label) in zip(lengths, STANDARD_SCRIPT, strict=True)
    ]
    return Trajectory(segments, speed_m_s=speed_m_s)
