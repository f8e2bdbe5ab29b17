"""Bulk little-endian CDR codec for the fixed-layout messages this package records.

rosbag2 stores each message as XCDR1 little-endian: a 4-byte encapsulation header
``00 01 00 00`` followed by the body, whose primitives are aligned to their size
relative to the end of that header. Both types handled here are a ``std_msgs/Header``
followed by a block of float64 values, so once the frame_id is fixed (it is, per topic)
every message of a topic has the same length and byte layout::

    offset (after header)   field
    0                       stamp.sec       int32
    4                       stamp.nanosec   uint32
    8                       frame_id length uint32 (bytes including the trailing NUL)
    12                      frame_id bytes, NUL, zero padding up to a multiple of 8
    align8(13 + len)        float64 block (3 for Vector3Stamped, 37 for Imu)

Encoding and decoding are therefore single numpy operations over an ``(N, size)``
uint8 array; a per-message typestore path remains only as a fallback for payloads
that do not share one layout (big-endian CDR, mixed lengths).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import cache
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.payloads import Payloads, as_matrix
from cberb_ros.interfaces import IMU, NS_PER_S, VECTOR3_STAMPED

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_VECTOR3_F64 = 3
_IMU_F64 = 4 + 9 + 3 + 9 + 3 + 9


class Vector3StampedBatch(NamedTuple):
    """Decoded ``geometry_msgs/msg/Vector3Stamped`` messages of one topic."""

    stamp_ns: npt.NDArray[np.int64]
    frame_id: str
    xyz: npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ImuBatch:
    """Decoded ``sensor_msgs/msg/Imu`` messages of one topic (SI units, REP 103)."""

    stamp_ns: npt.NDArray[np.int64]
    frame_id: str
    orientation_xyzw: npt.NDArray[np.float64]
    orientation_cov: npt.NDArray[np.float64]
    angular_velocity_rad_s: npt.NDArray[np.float64]
    angular_velocity_cov: npt.NDArray[np.float64]
    linear_acceleration_m_s2: npt.NDArray[np.float64]
    linear_acceleration_cov: npt.NDArray[np.float64]


@cache
def typestore() -> Any:
    """The rosbags typestore (ROS 2 Kilted) used for definitions, hashes and fallbacks."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_KILTED)


def encode_vector3_stamped(
    stamp_ns: npt.ArrayLike, frame_id: str, xyz: npt.ArrayLike
) -> npt.NDArray[np.uint8]:
    """Serialise ``geometry_msgs/msg/Vector3Stamped`` messages in bulk.

    Args:
        stamp_ns: Header stamps, shape (N,), integer nanoseconds.
        frame_id: Header frame_id shared by all messages.
        xyz: Vector components, shape (N, 3).

    Returns:
        ``(N, size)`` uint8 array; row ``i`` is the CDR payload of message ``i``.

    Raises:
        BagError: Shapes disagree, a stamp does not fit int32 seconds, or the frame_id
            contains a NUL.
    """
    stamps = _as_stamps(stamp_ns)
    values = _as_f64(xyz, "xyz", stamps.shape[0], _VECTOR3_F64)
    return _encode(stamps, frame_id, values)


def encode_temperature(
    stamp_ns: npt.ArrayLike, frame_id: str, temperature_c: npt.ArrayLike, variance: npt.ArrayLike
) -> npt.NDArray[np.uint8]:
    """Serialise ``sensor_msgs/msg/Temperature`` messages in bulk (degrees Celsius).

    The layout is a header and two float64 (temperature, variance), as Vector3Stamped's is a
    header and three, so the same encoder writes it.

    Raises:
        BagError: Shapes disagree, a stamp does not fit int32 seconds, or a NUL in frame_id.
    """
    stamps = _as_stamps(stamp_ns)
    values = np.column_stack(
        [
            np.broadcast_to(np.asarray(temperature_c, dtype=float), stamps.shape),
            np.broadcast_to(np.asarray(variance, dtype=float), stamps.shape),
        ]
    )
    return _encode(stamps, frame_id, _as_f64(values, "temperature", stamps.shape[0], 2))


def decode_vector3_stamped(payloads: Payloads) -> Vector3StampedBatch:
    """Deserialise ``geometry_msgs/msg/Vector3Stamped`` payloads of one topic in bulk.

    Raises:
        BagError: A payload is not a Vector3Stamped, or the messages mix frame_ids.
    """
    stamps, frame_id, values = _decode(payloads, _VECTOR3_F64, VECTOR3_STAMPED)
    return Vector3StampedBatch(stamps, frame_id, values)


def encode_imu(
    stamp_ns: npt.ArrayLike,
    frame_id: str,
    orientation_xyzw: npt.ArrayLike,
    orientation_cov: npt.ArrayLike,
    angular_velocity_rad_s: npt.ArrayLike,
    angular_velocity_cov: npt.ArrayLike,
    linear_acceleration_m_s2: npt.ArrayLike,
    linear_acceleration_cov: npt.ArrayLike,
) -> npt.NDArray[np.uint8]:
    """Serialise ``sensor_msgs/msg/Imu`` messages in bulk.

    Args:
        stamp_ns: Header stamps, shape (N,), integer nanoseconds.
        frame_id: Header frame_id shared by all messages.
        orientation_xyzw: Quaternions, shape (N, 4).
        orientation_cov: Row-major 3x3 covariances, shape (N, 9).
        angular_velocity_rad_s: Shape (N, 3).
        angular_velocity_cov: Shape (N, 9).
        linear_acceleration_m_s2: Shape (N, 3).
        linear_acceleration_cov: Shape (N, 9).

    Returns and raises as ``encode_vector3_stamped``.
    """
    stamps = _as_stamps(stamp_ns)
    n = stamps.shape[0]
    values = np.concatenate(
        [
            _as_f64(orientation_xyzw, "orientation_xyzw", n, 4),
            _as_f64(orientation_cov, "orientation_cov", n, 9),
            _as_f64(angular_velocity_rad_s, "angular_velocity_rad_s", n, 3),
            _as_f64(angular_velocity_cov, "angular_velocity_cov", n, 9),
            _as_f64(linear_acceleration_m_s2, "linear_acceleration_m_s2", n, 3),
            _as_f64(linear_acceleration_cov, "linear_acceleration_cov", n, 9),
        ],
        axis=1,
    )
    return _encode(stamps, frame_id, values)


def decode_imu(payloads: Payloads) -> ImuBatch:
    """Deserialise ``sensor_msgs/msg/Imu`` payloads of one topic in bulk.

    Raises:
        BagError: A payload is not an Imu, or the messages mix frame_ids.
    """
    stamps, frame_id, v = _decode(payloads, _IMU_F64, IMU)
    return ImuBatch(
        stamp_ns=stamps,
        frame_id=frame_id,
        orientation_xyzw=v[:, 0:4],
        orientation_cov=v[:, 4:13],
        angular_velocity_rad_s=v[:, 13:16],
        angular_velocity_cov=v[:, 16:25],
        linear_acceleration_m_s2=v[:, 25:28],
        linear_acceleration_cov=v[:, 28:37],
    )


class ImuMotion(NamedTuple):
    """What a truth consumer reads of one Imu: its frame, body rate and specific force."""

    frame_id: str
    angular_velocity_rad_s: tuple[float, float, float]
    linear_acceleration_m_s2: tuple[float, float, float]
    linear_acceleration_cov0: float  # -1 where the acceleration is not provided (REP 145)


_ENDIAN = {b"\x00\x01": "<", b"\x00\x00": ">"}  # CDR little- and big-endian encapsulation
# Angular velocity (3), its covariance skipped (72 bytes), linear acceleration (3) and the
# first element of its covariance.
_IMU_MOTION = {e: struct.Struct(f"{e}3d72x4d") for e in _ENDIAN.values()}
_UINT32 = {e: struct.Struct(f"{e}I") for e in _ENDIAN.values()}
_IMU_MOTION_AT = 8 * (4 + 9)  # angular velocity after orientation and its covariance


def _encapsulation(payload: bytes, what: str) -> str:
    """The byte order (struct prefix) of a CDR payload at least a header's stamp long.

    Raises:
        BagError: Not a CDR ``what`` (its encapsulation or length).
    """
    endian = _ENDIAN.get(bytes(payload[:2]))
    if endian is None or len(payload) < 16:
        msg = f"not a CDR {what} ({len(payload)} bytes, header {payload[:4]!r})"
        raise BagError(msg)
    return endian


def _after_header(payload: bytes, what: str, n_f64: int) -> tuple[str, int, str]:
    """Byte order, offset of the float64 block and frame_id of a Header-first payload.

    Raises:
        BagError: Not a CDR ``what`` (its encapsulation or frame_id length).
    """
    endian = _encapsulation(payload, what)
    (length,) = _UINT32[endian].unpack_from(payload, 12)
    start = 4 + ((12 + length + 7) & ~7)
    if length == 0 or len(payload) < start + 8 * n_f64:
        msg = f"not a CDR {what} ({len(payload)} bytes, frame_id length {length})"
        raise BagError(msg)
    frame = bytes(payload[16 : 16 + length - 1]).decode("utf-8", "replace")
    return endian, start, frame


def imu_motion(payload: bytes) -> ImuMotion:
    """The frame, angular velocity and linear acceleration of one serialised Imu.

    Reads the few fields with one ``struct`` call (a tenth of a microsecond against the
    tens a full deserialisation costs), for the truth input at a simulator's IMU rate.

    Raises:
        BagError: Not a CDR-encoded Imu (its encapsulation, length or frame_id).
    """
    endian, start, frame = _after_header(payload, IMU, _IMU_F64)
    if len(payload) != start + 8 * _IMU_F64:
        msg = f"not a CDR {IMU} ({len(payload)} bytes, {start + 8 * _IMU_F64} expected)"
        raise BagError(msg)
    wx, wy, wz, ax, ay, az, cov0 = _IMU_MOTION[endian].unpack_from(payload, start + _IMU_MOTION_AT)
    return ImuMotion(frame, (wx, wy, wz), (ax, ay, az), cov0)


_VECTOR3 = {e: struct.Struct(f"{e}3d") for e in _ENDIAN.values()}


def vector3_stamped_vector(payload: bytes) -> tuple[str, tuple[float, float, float]]:
    """The frame_id and vector of one serialised geometry_msgs/Vector3Stamped.

    Raises:
        BagError: Not a CDR-encoded Vector3Stamped (its encapsulation, length or frame_id).
    """
    endian, start, frame = _after_header(payload, VECTOR3_STAMPED, _VECTOR3_F64)
    if len(payload) != start + 8 * _VECTOR3_F64:
        msg = (
            f"not a CDR {VECTOR3_STAMPED} ({len(payload)} bytes, "
            f"{start + 8 * _VECTOR3_F64} expected)"
        )
        raise BagError(msg)
    x, y, z = _VECTOR3[endian].unpack_from(payload, start)
    return frame, (x, y, z)


# nav_msgs/Odometry after its header: child_frame_id, then pose (position 3, orientation 4,
# covariance 36) and twist (linear 3, angular 3, covariance 36), all float64.
_ODOMETRY_F64 = 3 + 4 + 36 + 3 + 3 + 36
_ODOMETRY_ANGULAR_AT = 8 * (3 + 4 + 36 + 3)


def odometry_twist_angular(payload: bytes) -> tuple[str, tuple[float, float, float]]:
    """The child_frame_id and ``twist.twist.angular`` of one serialised nav_msgs/Odometry.

    Raises:
        BagError: Not a CDR-encoded Odometry (its encapsulation, length or frame ids).
    """
    what = "nav_msgs/msg/Odometry"
    endian = _encapsulation(payload, what)
    uint32 = _UINT32[endian]
    (length,) = uint32.unpack_from(payload, 12)
    child_at = 4 + ((12 + length + 3) & ~3)  # the child_frame_id's length, 4-aligned
    if length == 0 or len(payload) < child_at + 4:
        msg = f"not a CDR {what} ({len(payload)} bytes, frame_id length {length})"
        raise BagError(msg)
    (child_len,) = uint32.unpack_from(payload, child_at)
    start = 4 + ((child_at - 4 + 4 + child_len + 7) & ~7)
    if child_len == 0 or len(payload) != start + 8 * _ODOMETRY_F64:
        msg = f"not a CDR {what} ({len(payload)} bytes, child_frame_id length {child_len})"
        raise BagError(msg)
    child = bytes(payload[child_at + 4 : child_at + 3 + child_len]).decode("utf-8", "replace")
    x, y, z = _VECTOR3[endian].unpack_from(payload, start + _ODOMETRY_ANGULAR_AT)
    return child, (x, y, z)


_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")


class StampedRecord:
    """One serialised message of a header and a float64 block, rewritten in place per sample.

    The publisher's hot path: a template serialised once (Vector3Stamped, Temperature and Imu
    are all a ``std_msgs/Header`` and float64 values), then per sample the stamp and a few of
    the values are packed into it and the bytes handed to rclpy's raw publish. That skips the
    conversion of a Python message, several microseconds a sample at 1 kHz.

    Args:
        template: The whole message in little-endian CDR (rclpy's ``serialize_message``).
        msgtype: Its type name, for the message of a refusal.
        n_f64: The number of float64 values of the type (3, 2 or 37).
        fields: Indices into the float64 block that :meth:`fill` writes, in its order.

    Raises:
        BagError: The template is not a little-endian ``msgtype`` of that layout.
    """

    def __init__(self, template: bytes, msgtype: str, n_f64: int, fields: tuple[int, ...]) -> None:
        endian, start, self.frame_id = _after_header(template, msgtype, n_f64)
        if endian != "<" or len(template) != start + 8 * n_f64:
            msg = f"template of {len(template)} bytes is not a little-endian CDR {msgtype}"
            raise BagError(msg)
        if any(not 0 <= i < n_f64 for i in fields):
            msg = f"fields {fields!r} outside the {n_f64} float64 values of {msgtype}"
            raise BagError(msg)
        self._buf = bytearray(template)
        self._at = tuple(start + 8 * i for i in fields)

    def fill(self, stamp_ns: int, *values: float) -> bytes:
        """The message at this stamp (integer ns) with ``values`` in ``fields``' places."""
        buf = self._buf
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        _STAMP.pack_into(buf, 4, sec, nanosec)
        pack = _F64.pack_into
        for at, v in zip(self._at, values, strict=True):
            pack(buf, at, v)
        return bytes(buf)


def split_rows(payloads: npt.NDArray[np.uint8]) -> list[bytes]:
    """One ``bytes`` object per row of an encoded ``(N, size)`` array."""
    size = payloads.shape[1] if payloads.ndim == 2 else 0
    blob = np.ascontiguousarray(payloads).tobytes()
    return [blob[i : i + size] for i in range(0, len(blob), size)] if size else []


# --- layout -------------------------------------------------------------------------


def _frame_id_bytes(frame_id: str) -> bytes:
    raw = frame_id.encode("utf-8")
    if b"\x00" in raw:
        msg = f"frame_id {frame_id!r} contains a NUL character; CDR strings cannot hold one"
        raise BagError(msg)
    return raw


def _float_offset(fid: bytes) -> int:
    """Offset of the float64 block from the end of the encapsulation header."""
    end = 12 + len(fid) + 1
    return (end + 7) & ~7


def _payload_size(fid: bytes, n_f64: int) -> int:
    return len(CDR_LE_HEADER) + _float_offset(fid) + 8 * n_f64


def _layout(fid: bytes, n_f64: int) -> np.dtype[np.void]:
    """Structured dtype of one whole payload (encapsulation header included)."""
    start = len(CDR_LE_HEADER)
    return np.dtype(
        {
            "names": ["sec", "nanosec", "fid_len", "values"],
            "formats": ["<i4", "<u4", "<u4", ("<f8", (n_f64,))],
            "offsets": [start, start + 4, start + 8, start + _float_offset(fid)],
            "itemsize": _payload_size(fid, n_f64),
        }
    )


def _as_stamps(stamp_ns: npt.ArrayLike) -> npt.NDArray[np.int64]:
    stamps = np.asarray(stamp_ns)
    if stamps.ndim != 1 or not (stamps.dtype.kind in "iu" or stamps.size == 0):
        msg = f"stamp_ns must be a 1-D integer array, got dtype {stamps.dtype} shape {stamps.shape}"
        raise BagError(msg)
    return stamps.astype(np.int64, copy=False)


def _as_f64(values: npt.ArrayLike, name: str, n: int, width: int) -> npt.NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (n, width):
        msg = f"{name} must have shape ({n}, {width}) to match stamp_ns, got {arr.shape}"
        raise BagError(msg)
    return arr


def _encode(
    stamps: npt.NDArray[np.int64], frame_id: str, values: npt.NDArray[np.float64]
) -> npt.NDArray[np.uint8]:
    fid = _frame_id_bytes(frame_id)
    dtype = _layout(fid, values.shape[1])
    n = stamps.shape[0]
    sec, nanosec = np.divmod(stamps, NS_PER_S)
    if n and (sec.min() < _INT32_MIN or sec.max() > _INT32_MAX):
        bad = stamps[(sec < _INT32_MIN) | (sec > _INT32_MAX)][0]
        msg = (
            f"stamp_ns {bad} does not fit builtin_interfaces/Time (int32 seconds); "
            f"allowed range [{_INT32_MIN * NS_PER_S}, {(_INT32_MAX + 1) * NS_PER_S})"
        )
        raise BagError(msg)
    rec = np.zeros(n, dtype=dtype)
    rec["sec"] = sec
    rec["nanosec"] = nanosec
    rec["fid_len"] = len(fid) + 1
    rec["values"] = values
    out = rec.view(np.uint8).reshape(n, dtype.itemsize)
    out[:, : len(CDR_LE_HEADER)] = np.frombuffer(CDR_LE_HEADER, np.uint8)
    if fid:
        out[:, 16 : 16 + len(fid)] = np.frombuffer(fid, np.uint8)
    return out


def _decode(
    payloads: Payloads, n_f64: int, msgtype: str
) -> tuple[npt.NDArray[np.int64], str, npt.NDArray[np.float64]]:
    if len(payloads) == 0:
        return np.zeros(0, np.int64), "", np.zeros((0, n_f64), np.float64)
    mat = as_matrix(payloads)
    if mat is None or mat.shape[1] < 16 or bytes(mat[0, :4]) != CDR_LE_HEADER:
        return _decode_per_message(payloads, n_f64, msgtype)
    fid_len = int(mat[0, 12:16].view("<u4")[0])
    fid = bytes(mat[0, 16 : 16 + max(fid_len - 1, 0)])
    if fid_len < 1 or mat.shape[1] != _payload_size(fid, n_f64):
        msg = f"{mat.shape[1]}-byte payload is not a {msgtype} (frame_id length field {fid_len})"
        raise BagError(msg)
    # One layout for the topic: every row must repeat header, frame_id and its NUL.
    fixed = mat[:, np.r_[0:4, 12 : 16 + fid_len]]
    if not np.array_equal(fixed, np.broadcast_to(fixed[0], fixed.shape)):
        return _decode_per_message(payloads, n_f64, msgtype)
    rec = np.ascontiguousarray(mat).reshape(-1).view(_layout(fid, n_f64))
    stamps = rec["sec"].astype(np.int64) * NS_PER_S + rec["nanosec"].astype(np.int64)
    return stamps, _frame_id_str(fid), np.array(rec["values"], dtype=np.float64)


def _frame_id_str(fid: bytes) -> str:
    try:
        return fid.decode("utf-8")
    except UnicodeDecodeError:
        msg = f"frame_id bytes {fid!r} are not UTF-8"
        raise BagError(msg) from None


def _decode_per_message(
    payloads: Payloads, n_f64: int, msgtype: str
) -> tuple[npt.NDArray[np.int64], str, npt.NDArray[np.float64]]:
    """Typestore fallback for payloads that do not share one little-endian layout."""
    store = typestore()
    rows = [bytes(p) for p in payloads]
    stamps = np.empty(len(rows), np.int64)
    values = np.empty((len(rows), n_f64), np.float64)
    frame_ids: set[str] = set()
    for i, raw in enumerate(rows):
        try:
            msg = store.deserialize_cdr(raw, msgtype)
        except Exception as exc:  # rosbags raises assorted errors on malformed data
            text = f"payload {i} ({len(raw)} bytes) is not a valid {msgtype}: {exc}"
            raise BagError(text) from None
        stamps[i] = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec
        frame_ids.add(msg.header.frame_id)
        values[i] = _flatten(msg, msgtype)
    if len(frame_ids) > 1:
        text = f"{msgtype} messages of one topic mix frame_ids {sorted(frame_ids)!r}"
        raise BagError(text)
    return stamps, frame_ids.pop(), values


def _flatten(msg: Any, msgtype: str) -> list[float]:
    if msgtype == VECTOR3_STAMPED:
        return [msg.vector.x, msg.vector.y, msg.vector.z]
    q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return [
        q.x,
        q.y,
        q.z,
        q.w,
        *msg.orientation_covariance,
        w.x,
        w.y,
        w.z,
        *msg.angular_velocity_covariance,
        a.x,
        a.y,
        a.z,
        *msg.linear_acceleration_covariance,
    ]
