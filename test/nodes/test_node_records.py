"""gyro_sim's outgoing messages kept serialised (StampedRecord): byte for byte rclpy's own.

The node publishes the bytes of a template rewritten in place; rclpy's
``serialize_message`` of the same Python message, filled the usual way, is the reference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import Imu, Temperature  # noqa: E402

from cberb_ros.bags.cdr import StampedRecord  # noqa: E402
from cberb_ros.bags.errors import BagError  # noqa: E402
from cberb_ros.interfaces import IMU, VECTOR3_STAMPED  # noqa: E402
from cberb_ros.nodes._common import (  # noqa: E402
    ImuTemplate,
    imu_record,
    stamp_from_ns,
    temperature_record,
    vector3_record,
)

FRAMES = ["", "x", "imu", "imu_link", "robot1/imu_link", "a" * 13]
RNG = np.random.default_rng(5)
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 1_797_346_162_935_174_509, 2**31 * 10**9 - 1]


def _values(n: int) -> list[float]:
    return [float(v) for v in RNG.normal(0.0, 1e3, n)]


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_one_axis_imu_record_is_rclpy_serialisation(frame: str, axis: str) -> None:
    record = imu_record(frame, axis)
    template = ImuTemplate(frame, axis)
    for stamp_ns in STAMPS:
        rate, variance = _values(2)
        want = serialize_message(template.fill(stamp_from_ns(stamp_ns), rate, variance))
        assert record.fill(stamp_ns, rate, variance) == want


@pytest.mark.parametrize("frame", FRAMES)
def test_three_axis_imu_record_is_rclpy_serialisation(frame: str) -> None:
    record = imu_record(frame, "xyz")
    template = ImuTemplate(frame, "xyz")
    for stamp_ns in STAMPS:
        v = _values(6)
        msg = template.fill_axes(stamp_from_ns(stamp_ns), (v[0], v[1], v[2]), (v[3], v[4], v[5]))
        got = record.fill(stamp_ns, *v)
        assert got == serialize_message(msg)
    back = deserialize_message(got, Imu)
    assert back.orientation_covariance[0] == -1.0  # REP 145: orientation not provided
    assert back.linear_acceleration_covariance[0] == -1.0
    assert back.angular_velocity_covariance[1] == 0.0


@pytest.mark.parametrize("frame", FRAMES)
def test_vector3_and_temperature_records_are_rclpy_serialisation(frame: str) -> None:
    vec, temp = vector3_record(frame), temperature_record(frame, 2.5e-3)
    for stamp_ns in STAMPS:
        x, y, z, c = _values(4)
        v = Vector3Stamped()
        v.header.frame_id = frame
        v.header.stamp = stamp_from_ns(stamp_ns)
        v.vector.x, v.vector.y, v.vector.z = x, y, z
        assert vec.fill(stamp_ns, x, y, z) == serialize_message(v)
        t = Temperature()
        t.header.frame_id = frame
        t.header.stamp = stamp_from_ns(stamp_ns)
        t.temperature, t.variance = c, 2.5e-3
        assert temp.fill(stamp_ns, c) == serialize_message(t)
    # Non-finite values pass through as IEEE 754, as rclpy's serialiser writes them.
    assert vec.fill(5, math.nan, math.inf, -0.0) == serialize_message(
        deserialize_message(vec.fill(5, math.nan, math.inf, -0.0), Vector3Stamped)
    )


def test_record_refusals() -> None:
    imu = serialize_message(Imu())
    with pytest.raises(BagError, match="not a little-endian CDR geometry_msgs/msg/Vector3Stamped"):
        StampedRecord(imu, VECTOR3_STAMPED, 3, (0,))
    with pytest.raises(BagError, match="outside the 37 float64 values"):
        StampedRecord(imu, IMU, 37, (37,))
    big_endian = b"\x00\x00" + imu[2:]
    with pytest.raises(BagError, match="not a CDR sensor_msgs/msg/Imu"):
        StampedRecord(big_endian, IMU, 37, (13,))
    record = StampedRecord(imu, IMU, 37, (13, 16))
    with pytest.raises(ValueError):
        record.fill(0, 1.0)  # fewer values than fields: a programming error, not data
