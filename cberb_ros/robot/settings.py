"""The robot-stack nodes' parameters, described once (the sensor's ``Setting`` record).

``truth_imu``, ``gaussian_imu`` and ``ahrs_filter`` declare these; their descriptors and
on-set validation, and the table in docs/nodes.md (``robot_parameter_table``, checked by
test/test_docs.py), derive from this list. All are read-only: set at start-up.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

# The sensor table's row format, so both tables read alike.
from ..sensor.settings import Setting, _fmt_default, _row
from .attitude import DEFAULT_GAIN
from .gaussian_imu import ADIS16448_BIAS, GaussianGyroNoise, stddev_for_arw

__all__ = [
    "AHRS_FILTER_NODE",
    "DEFAULT_GAUSSIAN_STDDEV_RAD_S",
    "GAUSSIAN_IMU_NODE",
    "ROBOT_SETTINGS",
    "TRUTH_IMU_NODE",
    "gaussian_noise_from",
    "robot_defaults",
    "robot_for_node",
    "robot_parameter_table",
]

TRUTH_IMU_NODE = "truth_imu"
GAUSSIAN_IMU_NODE = "gaussian_imu"
AHRS_FILTER_NODE = "ahrs_filter"

# The CBERB gyroscope's angle random walk at gyro_sim's defaults (`cberb budget`:
# arw_rad_s_per_sqrt_hz = 4.6758e-4) at 200 Hz; test/robot checks it against the budget.
DEFAULT_GAUSSIAN_STDDEV_RAD_S = round(stddev_for_arw(4.67575e-4, 200.0), 7)


def _read_only(name: str, default: float | int | bool | str, doc: str, **kw: Any) -> Setting:
    """A start-up setting of a robot-stack node (no `cberb simulate` flag)."""
    return Setting(name, default, doc, live=False, flag=None, **kw)


ROBOT_SETTINGS: tuple[Setting, ...] = (
    _read_only(
        "publish_rate",
        200.0,
        "rate of truth/imu; the timer runs on the node clock",
        unit="Hz",
        low=1.0,
        high=2000.0,
        nodes=(TRUTH_IMU_NODE,),
        notes="samples sit on a regular grid of the node clock, like gyro_sim's",
    ),
    _read_only(
        "frame_id",
        "imu_link",
        "frame_id of the published headers",
        nodes=(TRUTH_IMU_NODE,),
        notes="gaussian_imu and ahrs_filter copy the frame of what they receive",
    ),
    _read_only(
        "trajectory_duration",
        60.0,
        "length of the scripted trajectory (static, turns, climb, roll, static)",
        unit="s",
        low=0.5,
        high=86400.0,
        nodes=(TRUTH_IMU_NODE,),
        notes="the script's stretches are fractions of it; after it the body holds still",
    ),
    _read_only(
        "speed",
        0.0,
        "constant speed along the body x axis (adds omega x v to the specific force)",
        unit="m/s",
        low=-1000.0,
        high=1000.0,
        nodes=(TRUTH_IMU_NODE,),
        notes="0: turning in place, the accelerometer reads gravity only",
    ),
    _read_only(
        "start_subscribers",
        0,
        "hold the initial attitude until truth/imu has this many subscribers",
        low=0,
        high=1000,
        nodes=(TRUTH_IMU_NODE,),
        notes="publishes the static start meanwhile; 0 starts the motion at once",
    ),
    _read_only(
        "stddev",
        DEFAULT_GAUSSIAN_STDDEV_RAD_S,
        "white noise per sample (gz-sensors `stddev`)",
        unit="rad/s",
        low=0.0,
        high=10.0,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="default: the CBERB gyro's angle random walk at its defaults times sqrt(200 Hz)",
    ),
    _read_only(
        "bias_mean",
        ADIS16448_BIAS.bias_mean_rad_s,
        "mean of the turn-on bias (gz-sensors `bias_mean`)",
        unit="rad/s",
        low=-10.0,
        high=10.0,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="drawn once per axis, its sign flipped with probability 1/2",
    ),
    _read_only(
        "bias_stddev",
        ADIS16448_BIAS.bias_stddev_rad_s,
        "spread of the turn-on bias (gz-sensors `bias_stddev`)",
        unit="rad/s",
        low=0.0,
        high=10.0,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="default 0.5 deg/s, gz-sensors' ADIS16448 example",
    ),
    _read_only(
        "dynamic_bias_stddev",
        ADIS16448_BIAS.dynamic_bias_stddev_rad_s_per_sqrt_s,
        "driving noise of the Gauss-Markov bias (gz-sensors `dynamic_bias_stddev`)",
        unit="rad/s/sqrt(s)",
        low=0.0,
        high=10.0,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="stationary spread sigma sqrt(tau / 2); default 2 x 4 deg/h/sqrt(Hz) (ADIS16448)",
    ),
    _read_only(
        "dynamic_bias_correlation_time",
        ADIS16448_BIAS.dynamic_bias_correlation_time_s,
        "correlation time of the Gauss-Markov bias (gz-sensors `dynamic_bias_correlation_time`)",
        unit="s",
        low=0.0,
        high=1.0e9,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="0: no dynamic bias; the turn-on bias decays with it, as in gz-sensors",
    ),
    _read_only(
        "seed",
        0,
        "seed of the noise generator",
        low=0,
        high=2147483647,
        nodes=(GAUSSIAN_IMU_NODE,),
        notes="same seed, same noise",
    ),
    _read_only(
        "gain",
        DEFAULT_GAIN,
        "accelerometer feedback gain of the Fusion AHRS",
        unit="1/s",
        low=0.0,
        high=100.0,
        nodes=(AHRS_FILTER_NODE,),
        notes="tilt settles with this rate; 0 integrates the gyro alone",
    ),
    _read_only(
        "align_from_truth",
        True,
        "start from the first truth/imu orientation (skipping Fusion's 3 s start-up)",
        nodes=(AHRS_FILTER_NODE,),
        notes="false: start at the identity and level from the accelerometer",
    ),
    _read_only(
        "pairing_tolerance",
        0.05,
        "largest stamp difference between a gyro sample and the truth accelerometer used",
        unit="s",
        low=0.0,
        high=10.0,
        nodes=(AHRS_FILTER_NODE,),
        notes="a gyro sample without truth that close updates from the gyro alone (counted)",
    ),
)


def robot_for_node(node: str) -> tuple[Setting, ...]:
    """The parameters ``node`` declares, in declaration order."""
    return tuple(s for s in ROBOT_SETTINGS if node in s.nodes)


def robot_defaults(node: str) -> dict[str, Any]:
    return {s.name: s.default for s in robot_for_node(node)}


def gaussian_noise_from(values: Mapping[str, Any]) -> GaussianGyroNoise:
    """The gz-sensors noise of ``gaussian_imu``'s parameters."""
    return GaussianGyroNoise(
        stddev_rad_s=float(values["stddev"]),
        bias_mean_rad_s=float(values["bias_mean"]),
        bias_stddev_rad_s=float(values["bias_stddev"]),
        dynamic_bias_stddev_rad_s_per_sqrt_s=float(values["dynamic_bias_stddev"]),
        dynamic_bias_correlation_time_s=float(values["dynamic_bias_correlation_time"]),
    )


def robot_parameter_table() -> str:
    """The Markdown table of the robot-stack nodes' parameters (docs/nodes.md)."""
    head = ["name", "nodes", "default", "unit", "range", "live", "description", "notes"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in ROBOT_SETTINGS:
        rows.append(_row(s, f"`{s.name}`", _fmt_default(s), True))
    return "\n".join(rows) + "\n"
