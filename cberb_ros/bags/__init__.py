"""ROS-free bag layer: bulk CDR codec, crash-tolerant MCAP recording, reading, repair.

Typical use::

    from cberb_ros.bags import BagWriter, BagReader, encode_vector3_stamped
    with BagWriter("run1") as bag:
        bag.add_topic("/gyro/rate", VECTOR3_STAMPED, qos=[SENSOR_DATA_QOS])
        bag.write_many("/gyro/rate", stamp_ns, encode_vector3_stamped(stamp_ns, "gyro", xyz))
    raw = BagReader("run1").read_messages(["/gyro/rate"])["/gyro/rate"]
    stamp_ns, frame_id, xyz = decode_vector3_stamped(raw.payloads)
"""

from __future__ import annotations

from cberb_ros.bags.cdr import (
    ImuBatch,
    Vector3StampedBatch,
    decode_imu,
    decode_vector3_stamped,
    encode_imu,
    encode_vector3_stamped,
    split_rows,
)
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_writer import DEFAULT_CHUNK_DURATION_NS, DEFAULT_CHUNK_SIZE_BYTES
from cberb_ros.bags.metadata import RELIABLE_QOS, SENSOR_DATA_QOS, QosProfile
from cberb_ros.bags.reader import BagReader, RawMessages, TopicInfo, Truncation, read_bag
from cberb_ros.bags.repair import RepairReport, repair_bag
from cberb_ros.bags.writer import BagWriter
from cberb_ros.interfaces import IMU, VECTOR3_STAMPED

__all__ = [
    "DEFAULT_CHUNK_DURATION_NS",
    "DEFAULT_CHUNK_SIZE_BYTES",
    "IMU",
    "RELIABLE_QOS",
    "SENSOR_DATA_QOS",
    "VECTOR3_STAMPED",
    "BagError",
    "BagReader",
    "BagWriter",
    "ImuBatch",
    "QosProfile",
    "RawMessages",
    "RepairReport",
    "TopicInfo",
    "Truncation",
    "Vector3StampedBatch",
    "decode_imu",
    "decode_vector3_stamped",
    "encode_imu",
    "encode_vector3_stamped",
    "read_bag",
    "repair_bag",
    "split_rows",
]
