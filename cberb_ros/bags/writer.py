"""Crash-tolerant rosbag2 (MCAP storage, CDR) bag writer."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from cberb_ros import __version__
from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.lifecycle import Closing
from cberb_ros.bags.mcap_writer import (
    DEFAULT_CHUNK_DURATION_NS,
    DEFAULT_CHUNK_SIZE_BYTES,
    McapStreamWriter,
)
from cberb_ros.bags.metadata import (
    RELIABLE_QOS,
    BagMetadata,
    QosProfile,
    TopicRecord,
    dump_qos,
    write_metadata,
)
from cberb_ros.bags.payloads import BytesLike


@dataclass(frozen=True)
class _Topic:
    record: TopicRecord
    channel_id: int


class BagWriter(Closing):
    """Write a rosbag2 bag directory: ``metadata.yaml`` plus ``<name>_0.mcap``.

    The bag stays readable if the process dies: schemas and channels are on disk as
    soon as a topic is added, messages are flushed chunk by chunk (``chunk_size_bytes``
    of records at a time, spanning at most ``chunk_duration_ns`` of log time), and
    ``metadata.yaml`` exists from the start (zero counts, rewritten by :meth:`finish`).
    ``repair_bag`` restores index and counts after a crash.

    Args:
        path: Bag directory to create; it must not exist.
        chunk_size_bytes: Records per chunk, in bytes; at most this much is lost on a crash.
        chunk_duration_ns: Longest log-time span of one chunk (0.5 s; None: size alone).

    Raises:
        BagError: ``path`` exists or cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
        chunk_duration_ns: int | None = DEFAULT_CHUNK_DURATION_NS,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            msg = f"{self.path}: exists already; a bag is only written into a new directory"
            raise BagError(msg)
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            msg = f"{self.path}: cannot create bag directory: {exc.strerror or exc}"
            raise BagError(msg) from None
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._mcap = McapStreamWriter(
            self.mcap_path,
            chunk_size_bytes=chunk_size_bytes,
            chunk_duration_ns=chunk_duration_ns,
            library=f"cberb_ros {__version__}",
        )
        self._topics: dict[str, _Topic] = {}
        self._custom_data: dict[str, str] = {}
        self._schema_ids: dict[str, int] = {}
        self._finished = False
        self._write_metadata()

    # --- setup ----------------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        msgtype: str,
        *,
        qos: Sequence[QosProfile] = (RELIABLE_QOS,),
        msgdef: str | None = None,
        type_hash: str | None = None,
    ) -> None:
        """Register a topic; its schema and channel are written immediately.

        Args:
            name: Topic name, e.g. ``/gyro/rate``.
            msgtype: ROS 2 type, e.g. ``geometry_msgs/msg/Vector3Stamped``.
            qos: Offered QoS profiles recorded for the topic (one per publisher).
            msgdef: ``ros2msg`` definition; from the typestore when omitted.
            type_hash: RIHS01 type hash; from the typestore when omitted.

        Raises:
            BagError: Topic already added, or the type is unknown to the typestore.
        """
        self._check_open()
        if name in self._topics:
            msg = f"{self.path}: topic {name!r} added twice"
            raise BagError(msg)
        if msgdef is None or type_hash is None:
            store = typestore()
            if msgtype not in store.types:
                msg = (
                    f"message type {msgtype!r} unknown to the typestore; pass msgdef and type_hash"
                )
                raise BagError(msg)
            msgdef = store.generate_msgdef(msgtype, ros_version=2)[0] if msgdef is None else msgdef
            type_hash = store.hash_rihs01(msgtype) if type_hash is None else type_hash
        if msgtype not in self._schema_ids:
            self._schema_ids[msgtype] = self._mcap.add_schema(
                msgtype, "ros2msg", msgdef.encode("utf-8")
            )
        profiles = tuple(qos)
        channel_id = self._mcap.add_channel(
            name,
            "cdr",
            self._schema_ids[msgtype],
            {"offered_qos_profiles": dump_qos(profiles), "topic_type_hash": type_hash},
        )
        self._topics[name] = _Topic(TopicRecord(name, msgtype, profiles, type_hash), channel_id)
        self._write_metadata()

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in metadata.yaml ``custom_data`` (written at once)."""
        self._check_open()
        if not isinstance(key, str) or not isinstance(value, str):
            msg = f"custom_data needs str key and value, got {key!r}: {value!r}"
            raise BagError(msg)
        self._custom_data[key] = value
        self._write_metadata()

    # --- messages -------------------------------------------------------------------

    def write(self, topic: str, stamp_ns: int, payload: BytesLike) -> None:
        """Write one serialised message; ``stamp_ns`` becomes its log time."""
        self._mcap.add_message(self._channel(topic), int(stamp_ns), payload)

    def write_many(
        self,
        topic: str,
        stamp_ns: npt.ArrayLike,
        payloads: Sequence[BytesLike] | npt.NDArray[np.uint8],
    ) -> None:
        """Write a batch of serialised messages of one topic.

        Args:
            topic: A topic added before.
            stamp_ns: Log times, shape (N,), integer nanoseconds.
            payloads: N CDR payloads, or an ``(N, size)`` uint8 array from ``cdr.encode_*``.
        """
        self._mcap.add_messages(self._channel(topic), stamp_ns, payloads)

    def flush(self) -> None:
        """Close the pending chunk and hand it to the OS now."""
        self._check_open()
        self._mcap.flush()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._mcap.message_count

    @property
    def flushed_message_count(self) -> int:
        """Messages whose chunk is complete in the file (they survive a crash)."""
        return self._mcap.flushed_message_count

    # --- lifecycle ------------------------------------------------------------------

    def finish(self) -> None:
        """Flush, index and close the MCAP file, rewrite metadata.yaml. Safe to call twice."""
        if self._finished:
            return
        self._mcap.flush()
        self._mcap.add_metadata(
            "rosbag2", {"serialized_metadata": self._metadata().to_yaml(top_level=False)}
        )
        self._mcap.finish()
        self._finished = True
        self._write_metadata()

    close = finish

    # --- internals ------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._finished:
            msg = f"{self.path}: bag already finished"
            raise BagError(msg)

    def _channel(self, topic: str) -> int:
        entry = self._topics.get(topic)
        if entry is None:
            msg = f"{self.path}: topic {topic!r} not added (known: {sorted(self._topics)})"
            raise BagError(msg)
        return entry.channel_id

    def _metadata(self) -> BagMetadata:
        counts = self._mcap.channel_message_counts
        topics = tuple(
            TopicRecord(
                t.record.name,
                t.record.msgtype,
                t.record.offered_qos_profiles,
                t.record.type_description_hash,
                message_count=counts[t.channel_id],
            )
            for t in self._topics.values()
        )
        has_messages = self._mcap.message_count > 0
        start = self._mcap.message_start_ns if has_messages else 0
        return BagMetadata(
            relative_file_paths=(self.mcap_path.name,),
            topics=topics,
            starting_time_ns=start,
            duration_ns=self._mcap.message_end_ns - start if has_messages else 0,
            custom_data=dict(self._custom_data),
        )

    def _write_metadata(self) -> None:
        write_metadata(self.path, self._metadata())
