"""The package's ROS-facing names and conventions, as plain data (no ROS import).

One home for what the nodes, the bag tools and the offline simulator must agree on: topic
names, message type names, the sensor axes, the REP 145 "unmeasured" variance, the sample
grid of a publish rate and the diagnostics' status names.
"""

from __future__ import annotations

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
    "IMU_DATA_RAW",
    "MODAL_FREQUENCIES",
    "NS_PER_S",
    "RATE_ESTIMATE",
    "SPIN_RATE_CMD",
    "TOPIC_TYPES",
    "UNMEASURED_VARIANCE",
    "VECTOR3_STAMPED",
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

# --- topics (absolute names, as recorded from the root namespace) ---------------------------
SPIN_RATE_CMD = "/spin_rate_cmd"
MODAL_FREQUENCIES = "/modal_frequencies"
IMU_DATA_RAW = "/imu/data_raw"
RATE_ESTIMATE = "/rate_estimate"
DIAGNOSTICS = "/diagnostics"
GYRO_TOPICS = (SPIN_RATE_CMD, MODAL_FREQUENCIES, IMU_DATA_RAW, RATE_ESTIMATE, DIAGNOSTICS)
TOPIC_TYPES = {
    SPIN_RATE_CMD: VECTOR3_STAMPED,
    MODAL_FREQUENCIES: VECTOR3_STAMPED,
    IMU_DATA_RAW: IMU,
    RATE_ESTIMATE: IMU,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
}

# --- diagnostics ------------------------------------------------------------------------------
HARDWARE_ID = "cberb"
# gyro_sim's fully-qualified name when it runs in the root namespace.
GYRO_SIM_NODE = "/gyro_sim"
GYRO_STATUS_SUFFIX = "CBERB FM gyroscope"
ESTIMATOR_STATUS_SUFFIX = "CBERB rate estimator"


def status_name(node_fqn: str, suffix: str) -> str:
    """A DiagnosticStatus name: the node's fully-qualified name, then what it is."""
    return f"{node_fqn}: {suffix}"


def period_ns(rate_hz: float) -> int:
    """gyro_sim's sample period for a publish rate: ``round(1e9 / rate)``, at least 1 ns."""
    return max(1, round(NS_PER_S / rate_hz))
