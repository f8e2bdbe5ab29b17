"""Bags as other tools write them, for the tests: rosbags (MCAP, sqlite3) and mcap's writer.

Each writer takes the same messages (topic -> (type, log times, payloads)) and optional
``custom_data``, and writes a rosbag2 directory the way that tool does: ``rosbags.rosbag2``
with its MCAP storage (optionally zstd chunks) or sqlite3; ``mcap``'s writer with the ROS 2
profile, zstd or lz4 chunks of rosbag2's default size, the channel metadata and ``rosbag2``
metadata record rosbag2 writes, and a metadata.yaml in rosbag2's version 9 layout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.metadata import RELIABLE_QOS, dump_qos

Messages = Mapping[str, tuple[str, np.ndarray, list[bytes]]]
# rosbag2's MCAP storage default chunk size (its "zstd_fast" preset), bytes.
ROSBAG2_CHUNK_BYTES = 786_432


def _in_log_order(messages: Messages) -> list[tuple[int, str, bytes]]:
    rows = [
        (int(t), topic, payload)
        for topic, (_, log, payloads) in messages.items()
        for t, payload in zip(log.tolist(), payloads, strict=True)
    ]
    rows.sort(key=lambda r: r[0])
    return rows


def write_rosbags(
    path: Path, messages: Messages, custom: Mapping[str, str], *, storage: str, zstd: bool = False
) -> Path:
    """A bag written by ``rosbags.rosbag2.Writer`` (``storage``: ``mcap`` or ``sqlite3``)."""
    store = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if zstd:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    with writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=store)
            for topic, (msgtype, _, _) in messages.items()
        }
        for t, topic, payload in _in_log_order(messages):
            writer.write(conns[topic], t, payload)
    return path


def write_ros2_mcap(
    path: Path,
    messages: Messages,
    custom: Mapping[str, str],
    *,
    compression: str,
    chunk_size: int = ROSBAG2_CHUNK_BYTES,
) -> Path:
    """A bag as ``ros2 bag record`` writes it, through ``mcap``'s own writer (zstd or lz4)."""
    store = typestore()
    path.mkdir()
    mcap_path = path / f"{path.name}_0.mcap"
    qos = dump_qos([RELIABLE_QOS])
    info = _metadata(path, messages, custom)
    with mcap_path.open("wb") as f:
        writer = McapWriter(
            f,
            chunk_size=chunk_size,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.LZ4,
        )
        writer.start(profile="ros2", library="rosbag2 (test double)")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic, (msgtype, _, _) in messages.items():
            if msgtype not in schemas:
                text = store.generate_msgdef(msgtype, ros_version=2)[0]
                schemas[msgtype] = writer.register_schema(msgtype, "ros2msg", text.encode())
            channels[topic] = writer.register_channel(
                topic,
                "cdr",
                schemas[msgtype],
                {"offered_qos_profiles": qos, "topic_type_hash": store.hash_rihs01(msgtype)},
            )
        sequence: dict[str, int] = dict.fromkeys(messages, 0)
        for t, topic, payload in _in_log_order(messages):
            writer.add_message(channels[topic], t, payload, t, sequence=sequence[topic])
            sequence[topic] += 1
        writer.add_metadata(
            "rosbag2", {"serialized_metadata": yaml.safe_dump(info["rosbag2_bagfile_information"])}
        )
        writer.finish()
    (path / "metadata.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
    return path


def _metadata(path: Path, messages: Messages, custom: Mapping[str, str]) -> dict[str, Any]:
    store = typestore()
    start = min(int(log[0]) for _, log, _ in messages.values() if log.size)
    end = max(int(log[-1]) for _, log, _ in messages.values() if log.size)
    count = sum(len(p) for _, _, p in messages.values())
    return {
        "rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": topic,
                        "type": msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": [RELIABLE_QOS.to_dict()],
                        "type_description_hash": store.hash_rihs01(msgtype),
                    },
                    "message_count": len(payloads),
                }
                for topic, (msgtype, _, payloads) in messages.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f"{path.name}_0.mcap"],
            "files": [
                {
                    "path": f"{path.name}_0.mcap",
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": end - start},
                    "message_count": count,
                }
            ],
            "custom_data": dict(custom) or None,
            "ros_distro": "kilted",
        }
    }


WRITERS: dict[str, Callable[[Path, Messages, Mapping[str, str]], Path]] = {
    "rosbags-mcap": lambda p, m, c: write_rosbags(p, m, c, storage="mcap"),
    "rosbags-mcap-zstd": lambda p, m, c: write_rosbags(p, m, c, storage="mcap", zstd=True),
    "rosbags-sqlite3": lambda p, m, c: write_rosbags(p, m, c, storage="sqlite3"),
    "mcap-zstd": lambda p, m, c: write_ros2_mcap(p, m, c, compression="zstd"),
    "mcap-lz4": lambda p, m, c: write_ros2_mcap(p, m, c, compression="lz4"),
}


def parameter_event(node: str, params: Mapping[str, Any], stamp_ns: int) -> bytes:
    """An ``rcl_interfaces/msg/ParameterEvent`` declaring ``params`` (new parameters)."""
    store = typestore()
    t = store.types
    empty = {
        "byte_array_value": np.zeros(0, np.uint8),
        "bool_array_value": np.zeros(0, np.bool_),
        "integer_array_value": np.zeros(0, np.int64),
        "double_array_value": np.zeros(0, np.float64),
        "string_array_value": [],
    }

    def value(v: Any) -> Any:
        kind = 1 if isinstance(v, bool) else 2 if isinstance(v, int) else 3
        kind = 4 if isinstance(v, str) else 8 if isinstance(v, tuple) else kind
        return t["rcl_interfaces/msg/ParameterValue"](
            type=kind,
            bool_value=bool(v) if kind == 1 else False,
            integer_value=int(v) if kind == 2 else 0,
            double_value=float(v) if kind == 3 else 0.0,
            string_value=v if kind == 4 else "",
            **{**empty, **({"double_array_value": np.array(v, np.float64)} if kind == 8 else {})},
        )

    msg = t["rcl_interfaces/msg/ParameterEvent"](
        stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
        node=node,
        new_parameters=[
            t["rcl_interfaces/msg/Parameter"](name=k, value=value(v)) for k, v in params.items()
        ],
        changed_parameters=[],
        deleted_parameters=[],
    )
    return bytes(store.serialize_cdr(msg, "rcl_interfaces/msg/ParameterEvent"))
