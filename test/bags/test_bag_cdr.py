"""Bulk CDR codec against rosbags' typestore, the independent reference serialiser."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from rosbags.typesys import Stores, get_typestore

from cberb_ros.bags import (
    IMU,
    VECTOR3_STAMPED,
    BagError,
    decode_imu,
    decode_vector3_stamped,
    encode_imu,
    encode_vector3_stamped,
    split_rows,
)
from cberb_ros.bags.cdr import imu_motion, odometry_twist_angular, vector3_stamped_vector

STORE = get_typestore(Stores.ROS2_KILTED)
Time = STORE.types["builtin_interfaces/msg/Time"]
Header = STORE.types["std_msgs/msg/Header"]
Vector3 = STORE.types["geometry_msgs/msg/Vector3"]
Quaternion = STORE.types["geometry_msgs/msg/Quaternion"]
Vector3Stamped = STORE.types[VECTOR3_STAMPED]
Imu = STORE.types[IMU]

# Seconds must fit int32; nanoseconds anywhere in that range, negative stamps included.
stamps = hnp.arrays(
    np.int64, st.integers(0, 12), elements=st.integers(-(2**31) * 10**9, 2**31 * 10**9 - 1)
)
frame_ids = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=13
)
f64 = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _header(t_ns: int, frame_id: str) -> Any:
    sec, nsec = divmod(int(t_ns), 10**9)
    return Header(Time(sec, nsec), frame_id)


def _ref_vector3(stamp_ns: np.ndarray, frame_id: str, xyz: np.ndarray) -> list[bytes]:
    return [
        bytes(
            STORE.serialize_cdr(Vector3Stamped(_header(t, frame_id), Vector3(*v)), VECTOR3_STAMPED)
        )
        for t, v in zip(stamp_ns.tolist(), xyz.tolist(), strict=True)
    ]


def _ref_imu(stamp_ns: np.ndarray, frame_id: str, v: np.ndarray) -> list[bytes]:
    out = []
    for t, row in zip(stamp_ns.tolist(), v, strict=True):
        msg = Imu(
            _header(t, frame_id),
            Quaternion(*row[0:4].tolist()),
            row[4:13].copy(),
            Vector3(*row[13:16].tolist()),
            row[16:25].copy(),
            Vector3(*row[25:28].tolist()),
            row[28:37].copy(),
        )
        out.append(bytes(STORE.serialize_cdr(msg, IMU)))
    return out


@settings(max_examples=150, deadline=None)
@given(stamps, frame_ids, st.data())
def test_vector3_stamped_bytes_equal_typestore(
    stamp_ns: np.ndarray, frame_id: str, data: Any
) -> None:
    xyz = data.draw(hnp.arrays(np.float64, (stamp_ns.size, 3), elements=f64))
    encoded = encode_vector3_stamped(stamp_ns, frame_id, xyz)
    ref = _ref_vector3(stamp_ns, frame_id, xyz)
    assert split_rows(encoded) == ref

    batch = decode_vector3_stamped(ref)
    np.testing.assert_array_equal(batch.stamp_ns, stamp_ns)
    np.testing.assert_array_equal(batch.xyz, xyz)
    assert batch.frame_id == (frame_id if stamp_ns.size else "")
    # The encoded array decodes directly too, and agrees with typestore deserialisation.
    np.testing.assert_array_equal(decode_vector3_stamped(encoded).xyz, xyz)
    for raw, t, v in zip(ref, stamp_ns.tolist(), xyz, strict=True):
        msg = STORE.deserialize_cdr(raw, VECTOR3_STAMPED)
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
        assert msg.header.frame_id == frame_id
        np.testing.assert_array_equal([msg.vector.x, msg.vector.y, msg.vector.z], v)


@settings(max_examples=80, deadline=None)
@given(stamps, frame_ids, st.data())
def test_imu_bytes_equal_typestore(stamp_ns: np.ndarray, frame_id: str, data: Any) -> None:
    v = data.draw(hnp.arrays(np.float64, (stamp_ns.size, 37), elements=f64))
    parts = np.split(v, [4, 13, 16, 25, 28], axis=1)
    encoded = encode_imu(stamp_ns, frame_id, *parts)
    ref = _ref_imu(stamp_ns, frame_id, v)
    assert split_rows(encoded) == ref

    batch = decode_imu(ref)
    np.testing.assert_array_equal(batch.stamp_ns, stamp_ns)
    for got, want in zip(
        [
            batch.orientation_xyzw,
            batch.orientation_cov,
            batch.angular_velocity_rad_s,
            batch.angular_velocity_cov,
            batch.linear_acceleration_m_s2,
            batch.linear_acceleration_cov,
        ],
        parts,
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)
    for raw, t in zip(ref, stamp_ns.tolist(), strict=True):
        msg = STORE.deserialize_cdr(raw, IMU)
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t


@pytest.mark.parametrize("length", range(14))
def test_every_padding_case(length: int) -> None:
    """frame_id lengths 0..13 cover every padding before the 8-aligned float block."""
    frame_id = "abcdefghijklm"[:length]
    t = np.array([0, 1, 10**9 - 1, 1_700_000_000_123_456_789])
    xyz = np.arange(12.0).reshape(4, 3) - 5.5
    assert split_rows(encode_vector3_stamped(t, frame_id, xyz)) == _ref_vector3(t, frame_id, xyz)
    v = np.linspace(-1, 1, 4 * 37).reshape(4, 37)
    parts = np.split(v, [4, 13, 16, 25, 28], axis=1)
    assert split_rows(encode_imu(t, frame_id, *parts)) == _ref_imu(t, frame_id, v)


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("length", range(14))
def test_imu_motion_reads_one_message(length: int, little_endian: bool) -> None:
    """The truth input's one-message reader against rosbags' serialiser, either byte order."""
    frame_id = "abcdefghijklm"[:length]
    v = np.linspace(-3, 3, 37) + length
    msg = Imu(
        _header(12345, frame_id),
        Quaternion(*v[0:4].tolist()),
        v[4:13].copy(),
        Vector3(*v[13:16].tolist()),
        v[16:25].copy(),
        Vector3(*v[25:28].tolist()),
        v[28:37].copy(),
    )
    raw = bytes(STORE.serialize_cdr(msg, IMU, little_endian=little_endian))
    got = imu_motion(raw)
    assert got.frame_id == frame_id
    assert got.angular_velocity_rad_s == tuple(v[13:16].tolist())
    assert got.linear_acceleration_m_s2 == tuple(v[25:28].tolist())
    assert got.linear_acceleration_cov0 == v[28]


def test_imu_motion_refuses_what_is_not_an_imu() -> None:
    t, xyz = np.array([1]), np.zeros((1, 3))
    (vector,) = split_rows(encode_vector3_stamped(t, "imu_link", xyz))
    for bad in (vector, b"", b"\x00\x01\x00\x00", b"\x07" * 400):
        with pytest.raises(BagError, match="not a CDR sensor_msgs/msg/Imu"):
            imu_motion(bad)


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("length", range(14))
def test_vector3_stamped_vector_reads_one_message(length: int, little_endian: bool) -> None:
    """The command input's one-message reader against rosbags' serialiser."""
    frame_id = "abcdefghijklm"[:length]
    msg = Vector3Stamped(_header(7 * 10**9 + 3, frame_id), Vector3(0.25 + length, -1.5, 3e-9))
    raw = bytes(STORE.serialize_cdr(msg, VECTOR3_STAMPED, little_endian=little_endian))
    assert vector3_stamped_vector(raw) == (frame_id, (0.25 + length, -1.5, 3e-9))


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("child", range(0, 14, 3))
@pytest.mark.parametrize("length", range(0, 14))
def test_odometry_twist_angular_reads_one_message(
    length: int, child: int, little_endian: bool
) -> None:
    """The odometry input's reader: every padding of both frame ids, either byte order."""
    types = STORE.types
    Point = types["geometry_msgs/msg/Point"]
    Pose = types["geometry_msgs/msg/Pose"]
    PoseCov = types["geometry_msgs/msg/PoseWithCovariance"]
    Twist = types["geometry_msgs/msg/Twist"]
    TwistCov = types["geometry_msgs/msg/TwistWithCovariance"]
    Odometry = types["nav_msgs/msg/Odometry"]
    v = np.linspace(-4, 4, 85) + length
    msg = Odometry(
        _header(99, "abcdefghijklm"[:length]),
        "nopqrstuvwxyz"[:child],
        PoseCov(Pose(Point(*v[0:3].tolist()), Quaternion(*v[3:7].tolist())), v[7:43].copy()),
        TwistCov(Twist(Vector3(*v[43:46].tolist()), Vector3(*v[46:49].tolist())), v[49:].copy()),
    )
    raw = bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Odometry", little_endian=little_endian))
    assert odometry_twist_angular(raw) == ("nopqrstuvwxyz"[:child], tuple(v[46:49].tolist()))


def test_one_message_readers_refuse_other_types() -> None:
    t, xyz = np.array([1]), np.zeros((1, 3))
    (vector,) = split_rows(encode_vector3_stamped(t, "imu_link", xyz))
    imu = split_rows(
        encode_imu(t, "imu_link", *np.split(np.zeros((1, 37)), [4, 13, 16, 25, 28], 1))
    )
    for bad in (imu[0], b"", b"\x00\x01\x00\x00", b"\x07" * 400):
        with pytest.raises(BagError, match="not a CDR geometry_msgs/msg/Vector3Stamped"):
            vector3_stamped_vector(bad)
    for bad in (vector, imu[0], b"", b"\x00\x01\x00\x00" + b"\xff" * 20):
        with pytest.raises(BagError, match="not a CDR nav_msgs/msg/Odometry"):
            odometry_twist_angular(bad)


def test_decode_falls_back_for_big_endian() -> None:
    msg = Vector3Stamped(_header(5 * 10**9 + 7, "be"), Vector3(1.0, -2.0, 3.5))
    raw = [bytes(STORE.serialize_cdr(msg, VECTOR3_STAMPED, little_endian=False))] * 3
    batch = decode_vector3_stamped(raw)
    np.testing.assert_array_equal(batch.stamp_ns, [5 * 10**9 + 7] * 3)
    np.testing.assert_array_equal(batch.xyz, [[1.0, -2.0, 3.5]] * 3)
    assert batch.frame_id == "be"


def test_mixed_frame_ids_are_an_error() -> None:
    t, xyz = np.array([1]), np.zeros((1, 3))
    a = split_rows(encode_vector3_stamped(t, "left", xyz))
    b = split_rows(encode_vector3_stamped(t, "rite", xyz))  # same length, other frame
    c = split_rows(encode_vector3_stamped(t, "longer_frame", xyz))
    for payloads in (a + b, a + c):
        with pytest.raises(BagError, match="mix frame_ids"):
            decode_vector3_stamped(payloads)


def test_encode_rejects_bad_input() -> None:
    with pytest.raises(BagError, match="NUL"):
        encode_vector3_stamped(np.array([0]), "a\x00b", np.zeros((1, 3)))
    with pytest.raises(BagError, match=r"xyz must have shape \(2, 3\)"):
        encode_vector3_stamped(np.array([0, 1]), "f", np.zeros((3, 3)))
    with pytest.raises(BagError, match="does not fit builtin_interfaces/Time"):
        encode_vector3_stamped(np.array([2**31 * 10**9]), "f", np.zeros((1, 3)))
    with pytest.raises(BagError, match="1-D integer"):
        encode_vector3_stamped(np.array([0.5]), "f", np.zeros((1, 3)))


def test_decode_rejects_other_types() -> None:
    imu = split_rows(
        encode_imu(np.array([0]), "f", *np.split(np.zeros((1, 37)), [4, 13, 16, 25, 28], axis=1))
    )
    with pytest.raises(BagError, match="not a geometry_msgs/msg/Vector3Stamped"):
        decode_vector3_stamped(imu)
    with pytest.raises(BagError, match="not a valid"):
        decode_imu([b"\x00\x01\x00\x00\x01"])


def test_empty_batches() -> None:
    empty = encode_vector3_stamped(np.zeros(0, np.int64), "f", np.zeros((0, 3)))
    assert empty.shape == (0, 44)
    assert split_rows(empty) == []
    batch = decode_vector3_stamped([])
    assert batch.stamp_ns.shape == (0,) and batch.xyz.shape == (0, 3)
    assert decode_imu([]).angular_velocity_rad_s.shape == (0, 3)
