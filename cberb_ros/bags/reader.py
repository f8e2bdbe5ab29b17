"""Read rosbag2 MCAP bags (or bare .mcap files) in bulk, recovering truncated files."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any, Literal, Self

import numpy as np
import numpy.typing as npt
import yaml

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_indexed import McapSummary, read_indexed, read_summary
from cberb_ros.bags.mcap_records import ChannelMessages, McapChannel, order_by_time
from cberb_ros.bags.mcap_scan import McapScan, probe_mcap, scan_messages
from cberb_ros.bags.metadata import (
    METADATA_FILE,
    QosProfile,
    load_metadata_dict,
    parse_qos,
    topics_from_dict,
)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""


@dataclass(frozen=True)
class Truncation:
    """What survived of one truncated .mcap file."""

    path: Path
    file_size_bytes: int
    valid_bytes: int
    recovered_message_count: int
    reason: str

    def __str__(self) -> str:
        """One line for logs and the CLI."""
        return (
            f"{self.path}: truncated ({self.file_size_bytes} bytes, no footer); recovered "
            f"{self.recovered_message_count} messages from the first {self.valid_bytes} bytes"
            f" ({self.reason or 'clean record boundary'})"
        )


@dataclass(frozen=True, eq=False)
class RawMessages:
    """Serialised messages of one topic, ordered by log time."""

    topic: str
    msgtype: str
    log_time_ns: npt.NDArray[np.int64]
    payloads: list[bytes]

    def __len__(self) -> int:
        """Number of messages."""
        return len(self.payloads)


@dataclass
class _File:
    path: Path
    complete: bool
    summary: McapSummary | None = None
    scan: McapScan | None = None
    channels: dict[int, McapChannel] | None = None
    messages: dict[int, ChannelMessages] | None = None
    metadata: dict[str, dict[str, str]] | None = None


class BagReader:
    """Open a bag directory or a bare .mcap file.

    Complete bags are listed through ``rosbags`` and read through the chunk indexes in
    bulk. A truncated .mcap (a killed recording, a partial copy) is scanned up to its
    last intact record at open: ``truncated`` is then True, ``truncations`` says what was
    recovered, and topics and counts describe the recovered messages.

    Raises:
        BagError: Missing path, empty directory, not a bag, not an MCAP file, or a
            corrupt (not merely truncated) bag.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._info: dict[str, Any] | None = None
        files = self._resolve_files()
        self._files = [_File(f, probe_mcap(f)) for f in files]
        for entry in self._files:
            if entry.complete:
                entry.summary = read_summary(entry.path)
            else:
                scan, channels, messages, metadata = scan_messages(entry.path)
                entry.scan, entry.channels = scan, channels
                entry.messages, entry.metadata = messages, metadata
        self.truncations = tuple(
            Truncation(
                e.path,
                e.scan.file_size,
                e.scan.valid_bytes,
                sum(len(m.payloads) for m in (e.messages or {}).values()),
                e.scan.error,
            )
            for e in self._files
            if e.scan is not None
        )
        self.topics: dict[str, TopicInfo] = (
            self._topics_from_files() if self.truncated else self._topics_from_rosbags()
        )

    @property
    def files(self) -> tuple[Path, ...]:
        """The .mcap files of the bag."""
        return tuple(e.path for e in self._files)

    @property
    def truncated(self) -> bool:
        """True if any file was truncated (only recovered messages are visible)."""
        return bool(self.truncations)

    @property
    def recovered_message_count(self) -> int:
        """Messages recovered from truncated files."""
        return sum(t.recovered_message_count for t in self.truncations)

    @property
    def message_count(self) -> int:
        """Messages over all topics."""
        return sum(t.message_count for t in self.topics.values())

    def read_messages(self, topics: Collection[str] | None = None) -> dict[str, RawMessages]:
        """Raw messages of the given topics (all when None), each ordered by log time.

        Raises:
            BagError: A topic is not in the bag, or a chunk is corrupt.
        """
        names = list(self.topics) if topics is None else list(topics)
        if unknown := [t for t in names if t not in self.topics]:
            msg = f"{self.path}: no topic {unknown!r} (topics: {sorted(self.topics)})"
            raise BagError(msg)
        wanted = set(names)
        times: dict[str, list[npt.NDArray[np.int64]]] = {t: [] for t in names}
        payloads: dict[str, list[bytes]] = {t: [] for t in names}
        for entry in self._files:
            for topic, part in self._read_file(entry, wanted):
                times[topic].append(part.log_time_ns)
                payloads[topic].extend(part.payloads)
        out = {}
        for topic in names:
            if len(times[topic]) == 1:
                log, rows = times[topic][0], payloads[topic]
            else:
                log = np.concatenate(times[topic]) if times[topic] else np.zeros(0, np.int64)
                merged = order_by_time(log, payloads[topic])
                log, rows = merged.log_time_ns, merged.payloads
            out[topic] = RawMessages(topic, self.topics[topic].msgtype, log, rows)
        return out

    def read_custom_data(self) -> dict[str, str]:
        """``custom_data`` of metadata.yaml (or of the MCAP ``rosbag2`` metadata record)."""
        if self._info is not None:
            return _str_dict(self._info.get("custom_data"))
        for entry in self._files:
            records = entry.summary.metadata if entry.summary else entry.metadata or {}
            text = records.get("rosbag2", {}).get("serialized_metadata")
            if text:
                try:
                    info = yaml.safe_load(text)
                except yaml.YAMLError:
                    continue
                if isinstance(info, dict):
                    return _str_dict(info.get("custom_data"))
        return {}

    def close(self) -> None:
        """Release cached recovered messages."""
        for entry in self._files:
            entry.messages = None

    def __enter__(self) -> Self:
        """The reader itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> Literal[False]:
        """Close."""
        self.close()
        return False

    # --- internals ------------------------------------------------------------------

    def _resolve_files(self) -> list[Path]:
        path = self.path
        if not path.exists():
            msg = f"{path}: no such bag (neither a directory nor a file)"
            raise BagError(msg)
        if not path.is_dir():
            return [path]
        meta = path / METADATA_FILE
        if meta.exists():
            self._info = load_metadata_dict(meta)
            storage = self._info.get("storage_identifier")
            if storage != "mcap":
                msg = f"{meta}: storage {storage!r} is not supported (only 'mcap')"
                raise BagError(msg)
            names = self._info.get("relative_file_paths") or []
            files = [path / PurePath(str(n)).name for n in names]
            if missing := [str(f) for f in files if not f.exists()]:
                msg = f"{path}: metadata.yaml lists missing storage files {missing}"
                raise BagError(msg)
            return files
        files = sorted(path.glob("*.mcap"))
        if files:
            return files
        if not any(path.iterdir()):
            msg = f"{path}: empty directory, not a bag"
            raise BagError(msg)
        msg = f"{path}: not a bag (no {METADATA_FILE} and no .mcap file)"
        raise BagError(msg)

    def _topics_from_rosbags(self) -> dict[str, TopicInfo]:
        if self.path.is_dir() and self._info is None:
            return self._topics_from_files()
        if self.path.is_file() and self.path.suffix != ".mcap":
            msg = f"{self.path}: an MCAP file needs the .mcap suffix to be read as a bag"
            raise BagError(msg)
        from rosbags.rosbag2 import Reader

        try:
            with Reader(self.path) as reader:
                topics = {n: _topic_from_rosbags(n, i) for n, i in reader.topics.items()}
        except BagError:
            raise
        except Exception as exc:  # rosbags: ReaderError, FileNotFoundError, KeyError...
            msg = f"{self.path}: not a readable rosbag2 bag: {exc}"
            raise BagError(msg) from None
        # Counts from the files' own statistics: metadata.yaml can be stale after a crash.
        if all(e.summary is not None for e in self._files):
            counts: dict[str, int] = dict.fromkeys(topics, 0)
            for entry in self._files:
                assert entry.summary is not None
                for cid, ch in entry.summary.channels.items():
                    n = entry.summary.channel_message_counts.get(cid, 0)
                    counts[ch.topic] = counts.get(ch.topic, 0) + n
            topics = {
                name: dataclasses.replace(info, message_count=counts.get(name, 0))
                for name, info in topics.items()
            }
        return topics

    def _topics_from_files(self) -> dict[str, TopicInfo]:
        """Topics from metadata.yaml and the files' channels; counts from the files."""
        declared = {t.name: t for t in topics_from_dict(self._info)} if self._info else {}
        counts: dict[str, int] = dict.fromkeys(declared, 0)
        found: dict[str, McapChannel] = {}
        for entry in self._files:
            channels = entry.summary.channels if entry.summary else entry.channels or {}
            for cid, ch in channels.items():
                found.setdefault(ch.topic, ch)
                if entry.summary:
                    n = entry.summary.channel_message_counts.get(cid, 0)
                else:
                    n = len(entry.messages[cid].payloads) if entry.messages else 0
                counts[ch.topic] = counts.get(ch.topic, 0) + n
        topics = {}
        for name, count in counts.items():
            if name in declared:
                d = declared[name]
                topics[name] = TopicInfo(
                    name, d.msgtype, count, d.offered_qos_profiles, d.type_description_hash
                )
            else:
                ch = found[name]
                topics[name] = TopicInfo(
                    name,
                    ch.schema_name,
                    count,
                    parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                    ch.metadata.get("topic_type_hash", ""),
                )
        return topics

    def _read_file(self, entry: _File, wanted: set[str]) -> list[tuple[str, ChannelMessages]]:
        if entry.messages is not None and entry.channels is not None:
            channels, messages = entry.channels, entry.messages
        elif entry.summary is not None and entry.summary.indexed:
            channels = entry.summary.channels
            cids = [cid for cid, ch in channels.items() if ch.topic in wanted]
            messages = read_indexed(entry.path, entry.summary, cids)
        else:
            _, channels, messages, _ = scan_messages(entry.path, wanted)
        return [
            (channels[cid].topic, part)
            for cid, part in messages.items()
            if channels[cid].topic in wanted
        ]


def read_bag(path: str | Path, topics: Collection[str] | None = None) -> dict[str, RawMessages]:
    """Raw messages of a bag in one call; see :class:`BagReader`."""
    with BagReader(path) as reader:
        return reader.read_messages(topics)


def _str_dict(value: Any) -> dict[str, str]:
    if not isinstance(value, Mapping):
        return {}
    return {str(k): str(v) for k, v in value.items()}


def _topic_from_rosbags(name: str, info: Any) -> TopicInfo:
    first = info.connections[0] if info.connections else None
    qos = getattr(first.ext, "offered_qos_profiles", []) if first else []
    return TopicInfo(
        name=name,
        msgtype=info.msgtype or "",
        message_count=info.msgcount,
        offered_qos_profiles=tuple(_qos_from_rosbags(q) for q in qos),
        type_description_hash=first.digest if first else "",
    )


def _qos_from_rosbags(q: Any) -> QosProfile:
    def duration(t: Any) -> dict[str, int]:
        return {"sec": t.sec, "nsec": t.nsec}

    return QosProfile.from_dict(
        {
            "history": q.history.name.lower(),
            "depth": q.depth,
            "reliability": q.reliability.name.lower(),
            "durability": q.durability.name.lower(),
            "deadline": duration(q.deadline),
            "lifespan": duration(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": duration(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions,
        }
    )
