"""The package's ROS-facing names and conventions, as plain data (no ROS import).

One home for what the nodes, the bag tools and the offline simulator must agree on: topic
names, message type names, the sensor axes, the REP 145 "unmeasured" variance, the sample
grid of a publish rate and the diagnostics' status names.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "AXES",
    "AXIS_FREQUENCIES",
    "THREE_AXES",
    "SENSITIVE_AXES",
    "axis_frequencies_topic",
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
    "RECORD_TOPICS",
    "SPIN_RATE_APPLIED",
    "absent_layout",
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
# ``sensitive_axis`` of the three-axis unit: one gyro per body axis.
THREE_AXES = "xyz"
SENSITIVE_AXES = (*AXES, THREE_AXES)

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


def axis_frequencies_topic(axis: str) -> str:
    """The three-axis unit's ``modal_frequencies`` of one gyro: ``/modal_frequencies/<axis>``."""
    return f"{MODAL_FREQUENCIES}/{axis}"


# The three-axis unit's frequency topics, one per gyro; ``cberb record`` subscribes them as
# well as the one-axis ``/modal_frequencies`` (RECORD_TOPICS), whichever layout runs.
AXIS_FREQUENCIES = tuple(axis_frequencies_topic(a) for a in AXES)
RECORD_TOPICS = (*RECORDED_TOPICS, *AXIS_FREQUENCIES)


def absent_layout(recorded: set[str] | dict[str, int]) -> tuple[str, ...]:
    """The frequency topics of the layout a recording did not see (not "missing"): the
    three axes' when ``/modal_frequencies`` came, the one-axis topic when an axis' came."""
    if any(t in recorded for t in AXIS_FREQUENCIES):
        return (MODAL_FREQUENCIES,)
    if MODAL_FREQUENCIES in recorded:
        return AXIS_FREQUENCIES
    return ()


TOPIC_TYPES = {
    SPIN_RATE_CMD: VECTOR3_STAMPED,
    SPIN_RATE_APPLIED: VECTOR3_STAMPED,
    MODAL_FREQUENCIES: VECTOR3_STAMPED,
    IMU_DATA_RAW: IMU,
    RATE_ESTIMATE: IMU,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
    IMU_TEMPERATURE: TEMPERATURE,
    TEMPERATURE_INPUT: TEMPERATURE,
    **dict.fromkeys(AXIS_FREQUENCIES, VECTOR3_STAMPED),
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
