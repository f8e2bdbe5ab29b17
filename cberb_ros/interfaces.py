"""The package's ROS-facing names and conventions, as plain data (no ROS import).

One home for what the nodes, the bag tools and the offline simulator must agree on: topic
names, message type names, the sensor axes, the REP 145 "unmeasured" variance, the sample
grid of a publish rate and the diagnostics' status names.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "AXES",
    "DIAGNOSTICS",
    "DIAGNOSTIC_ARRAY",
    "ESTIMATOR_STATUS_SUFFIX",
    "GYRO_STATUS_SUFFIX",
    "GYRO_SIM_NODE",
    "GYRO_TOPICS",
    "HARDWARE_ID",
    "IMU",
    "IMU_DATA",
    "IMU_DATA_RAW",
    "IMU_TEMPERATURE",
    "MODAL_FREQUENCIES",
    "NS_PER_S",
    "ODOMETRY",
    "RATE_INPUTS",
    "RATE_ESTIMATE",
    "RECORDED_TOPICS",
    "SPIN_RATE_APPLIED",
    "SPIN_RATE_CMD",
    "TEMPERATURE",
    "TEMPERATURE_INPUT",
    "TOPIC_TYPES",
    "TRUTH_IMU",
    "TRUTH_ODOM",
    "UNMEASURED_VARIANCE",
    "VECTOR3_STAMPED",
    "ZERO_CELSIUS_K",
    "celsius_to_kelvin",
    "kelvin_to_celsius",
    "period_ns",
    "status_name",
]

NS_PER_S = 1_000_000_000

# Body axes of the sensor frame (REP 103), in the order of a Vector3.
AXES = ("x", "y", "z")

# REP 145: a measured axis carries its variance; an axis this sensor does not measure gets
# this large variance (not -1, which would mark the whole angular velocity as absent).
UNMEASURED_VARIANCE = 1.0e6

# --- message types --------------------------------------------------------------------------
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
IMU = "sensor_msgs/msg/Imu"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
TEMPERATURE = "sensor_msgs/msg/Temperature"
ODOMETRY = "nav_msgs/msg/Odometry"

# --- topics (absolute names, as recorded from the root namespace) ---------------------------
SPIN_RATE_CMD = "/spin_rate_cmd"
# What gyro_sim applies, whatever drives it (the truth of a bag): the rate on the sensitive
# axis after clamping to the device's range, same stamp as the sample.
SPIN_RATE_APPLIED = "/spin_rate_applied"
TRUTH_IMU = "/truth/imu"  # input=imu: an ideal IMU (a simulator's), angular velocity
TRUTH_ODOM = "/truth/odom"  # input=odometry: twist.twist.angular, in the child frame
MODAL_FREQUENCIES = "/modal_frequencies"
IMU_DATA_RAW = "/imu/data_raw"
RATE_ESTIMATE = "/rate_estimate"
DIAGNOSTICS = "/diagnostics"
IMU_TEMPERATURE = "/imu/temperature"  # gyro_sim's on-chip sensor, every sample
TEMPERATURE_INPUT = "/temperature"  # the device temperature gyro_sim takes as input
# An attitude filter's output (the robot-stack demo: ahrs_filter).
IMU_DATA = "/imu/data"
# The topics replay needs; RECORDED_TOPICS adds what a bag carries beyond them.
GYRO_TOPICS = (SPIN_RATE_CMD, MODAL_FREQUENCIES, IMU_DATA_RAW, RATE_ESTIMATE, DIAGNOSTICS)
RECORDED_TOPICS = (*GYRO_TOPICS, IMU_TEMPERATURE, SPIN_RATE_APPLIED)
TOPIC_TYPES = {
    SPIN_RATE_CMD: VECTOR3_STAMPED,
    SPIN_RATE_APPLIED: VECTOR3_STAMPED,
    MODAL_FREQUENCIES: VECTOR3_STAMPED,
    IMU_DATA_RAW: IMU,
    RATE_ESTIMATE: IMU,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
    IMU_TEMPERATURE: TEMPERATURE,
    TEMPERATURE_INPUT: TEMPERATURE,
    IMU_DATA: IMU,
    TRUTH_IMU: IMU,
}

# gyro_sim's `input` parameter: what drives the rate, and the (relative) topic it reads.
RATE_INPUTS = {"command": SPIN_RATE_CMD[1:], "imu": TRUTH_IMU[1:], "odometry": TRUTH_ODOM[1:]}

# --- diagnostics ------------------------------------------------------------------------------
HARDWARE_ID = "cberb"
# gyro_sim's fully-qualified name when it runs in the root namespace.
GYRO_SIM_NODE = "/gyro_sim"
GYRO_STATUS_SUFFIX = "CBERB FM gyroscope"
ESTIMATOR_STATUS_SUFFIX = "CBERB rate estimator"


def status_name(node_fqn: str, suffix: str) -> str:
    """A DiagnosticStatus name: the node's fully-qualified name, then what it is."""
    return f"{node_fqn}: {suffix}"


# sensor_msgs/Temperature carries degrees Celsius; the package works in kelvin.
ZERO_CELSIUS_K = 273.15


def kelvin_to_celsius(temperature_k: Any) -> Any:
    """K to degrees Celsius (a float or an array)."""
    return temperature_k - ZERO_CELSIUS_K


def celsius_to_kelvin(temperature_c: Any) -> Any:
    """Degrees Celsius to K (a float or an array)."""
    return temperature_c + ZERO_CELSIUS_K


def period_ns(rate_hz: float) -> int:
    """gyro_sim's sample period for a publish rate: ``round(1e9 / rate)``, at least 1 ns."""
    return max(1, round(NS_PER_S / rate_hz))
