"""ROS-free parts of the robot-stack demo: a truth trajectory, a Gaussian IMU, an AHRS.

``trajectory`` gives the ideal IMU a simulator would publish (attitude, body rate, specific
force) in closed form; ``gaussian_imu`` the gz-sensors Gaussian gyroscope the CBERB gyro is
compared with; ``attitude`` the Fusion AHRS that consumes either; ``metrics`` the heading,
tilt and attitude errors against the truth. numpy and scipy only (``imufusion`` on first use
of the filter); the nodes in ``cberb_ros.nodes`` are thin adapters over these.
"""

from __future__ import annotations

from .attitude import DEFAULT_GAIN, AttitudeFilter, FilterUnavailable, run_filter
from .gaussian_imu import ADIS16448_BIAS, GaussianGyro, GaussianGyroNoise, stddev_for_arw
from .metrics import AttitudeErrors, ErrorSummary, attitude_errors, interpolate_attitude, summarise
from .trajectory import (
    STANDARD_GRAVITY_M_S2,
    Segment,
    Trajectory,
    TrajectoryState,
    standard_trajectory,
)

__all__ = [
    "ADIS16448_BIAS",
    "DEFAULT_GAIN",
    "STANDARD_GRAVITY_M_S2",
    "AttitudeErrors",
    "AttitudeFilter",
    "ErrorSummary",
    "FilterUnavailable",
    "GaussianGyro",
    "GaussianGyroNoise",
    "Segment",
    "Trajectory",
    "TrajectoryState",
    "attitude_errors",
    "interpolate_attitude",
    "run_filter",
    "standard_trajectory",
    "stddev_for_arw",
    "summarise",
]
