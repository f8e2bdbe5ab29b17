"""rosbag2 ``metadata.yaml`` (version 9) and offered QoS profiles, without ROS."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cberb_ros.bags.errors import BagError
from cberb_ros.interfaces import NS_PER_S

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = (
    "system_default",
    "automatic",
    "manual_by_node",
    "manual_by_topic",
    "unknown",
    "best_available",
)

try:  # libyaml is several times faster; plain PyYAML is the fallback
    _Dumper: Any = yaml.CSafeDumper
    _Loader: Any = yaml.CSafeLoader
except AttributeError:  # pragma: no cover
    _Dumper, _Loader = yaml.SafeDumper, yaml.SafeLoader


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile as rosbag2 records it (durations in ns, None = infinite)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int | None = None
    lifespan_ns: int | None = None
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int | None = None
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        """Check every enum value against what rosbag2 knows."""
        for name, allowed in (
            ("history", _HISTORY),
            ("reliability", _RELIABILITY),
            ("durability", _DURABILITY),
            ("liveliness", _LIVELINESS),
        ):
            if getattr(self, name) not in allowed:
                msg = f"QoS {name} {getattr(self, name)!r} is not one of {allowed}"
                raise BagError(msg)
        if self.depth < 0:
            msg = f"QoS depth {self.depth} must be >= 0"
            raise BagError(msg)

    def to_dict(self) -> dict[str, Any]:
        """The rosbag2 v9 mapping (enum names in lower case, durations as sec/nsec)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, dct: Mapping[str, Any]) -> QosProfile:
        """Parse a v9 (names) or v8 (integer enums) profile; unknown values map to unknown."""

        def enum(key: str, allowed: tuple[str, ...], unknown: str) -> str:
            value = dct.get(key, unknown)
            if isinstance(value, int):
                return allowed[value] if 0 <= value < len(allowed) else unknown
            value = str(value).lower()
            return value if value in allowed else unknown

        return cls(
            history=enum("history", _HISTORY, "unknown"),
            depth=int(dct.get("depth", 0)),
            reliability=enum("reliability", _RELIABILITY, "unknown"),
            durability=enum("durability", _DURABILITY, "unknown"),
            deadline_ns=_parse_duration(dct.get("deadline")),
            lifespan_ns=_parse_duration(dct.get("lifespan")),
            liveliness=enum("liveliness", _LIVELINESS, "unknown"),
            liveliness_lease_duration_ns=_parse_duration(dct.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(dct.get("avoid_ros_namespace_conventions")),
        )


RELIABLE_QOS = QosProfile()
"""rclpy's default publisher profile: reliable, volatile, keep-last 10."""

SENSOR_DATA_QOS = QosProfile(depth=5, reliability="best_effort")
"""rclpy's ``qos_profile_sensor_data``: best effort, volatile, keep-last 5."""


def _duration(ns: int | None) -> dict[str, int]:
    if ns is None:
        return dict(_INFINITE)
    sec, nsec = divmod(int(ns), NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def _parse_duration(dct: Any) -> int | None:
    if not isinstance(dct, Mapping):
        return None
    sec, nsec = int(dct.get("sec", 0)), int(dct.get("nsec", 0))
    if sec >= _INFINITE["sec"] or (sec, nsec) == (0x7FFFFFFF, 0xFFFFFFFF):
        return None
    return sec * NS_PER_S + nsec


def dump_qos(profiles: Sequence[QosProfile]) -> str:
    """Profiles as the YAML string rosbag2 stores in MCAP channel metadata."""
    if not profiles:
        return ""
    return str(yaml.dump([p.to_dict() for p in profiles], Dumper=_Dumper, sort_keys=False)).strip()


def parse_qos(value: Any) -> tuple[QosProfile, ...]:
    """Profiles from a metadata.yaml list or a YAML string (v8 and channel metadata)."""
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            value = yaml.load(value, Loader=_Loader)
        except yaml.YAMLError as exc:
            msg = f"offered_qos_profiles is not valid YAML: {exc}"
            raise BagError(msg) from None
    if not isinstance(value, list):
        return ()
    try:
        return tuple(QosProfile.from_dict(x) for x in value if isinstance(x, Mapping))
    except (TypeError, ValueError) as exc:  # a number field holding text, say
        msg = f"offered_qos_profiles is malformed: {exc}"
        raise BagError(msg) from None


@dataclass(frozen=True)
class TopicRecord:
    """One topic of a bag as metadata.yaml describes it."""

    name: str
    msgtype: str
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0
    # The profiles as a file's channel metadata spells them (YAML), written out as they are:
    # rosbag2 readers match channels to topics by the literal values (an infinite duration
    # is spelt differently by different distributions).
    qos_yaml: str = ""

    def qos_for_yaml(self) -> list[Any]:
        """The ``offered_qos_profiles`` list of metadata.yaml."""
        if self.qos_yaml:
            try:
                raw = yaml.load(self.qos_yaml, Loader=_Loader)
            except yaml.YAMLError:
                raw = None
            if isinstance(raw, list):
                return raw
        return [q.to_dict() for q in self.offered_qos_profiles]


@dataclass(frozen=True)
class BagMetadata:
    """Contents of a rosbag2 metadata.yaml that this package writes and reads."""

    relative_file_paths: tuple[str, ...]
    topics: tuple[TopicRecord, ...]
    starting_time_ns: int = 0
    duration_ns: int = 0
    custom_data: Mapping[str, str] = field(default_factory=dict)
    file_message_counts: tuple[int, ...] = ()
    storage_identifier: str = "mcap"

    @property
    def message_count(self) -> int:
        """Messages over all topics."""
        return sum(t.message_count for t in self.topics)

    def to_dict(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping."""
        counts = self.file_message_counts or (self.message_count,) * bool(self.relative_file_paths)
        return {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": t.qos_for_yaml(),
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": list(self.relative_file_paths),
            "files": [
                {
                    "path": path,
                    "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
                    "duration": {"nanoseconds": self.duration_ns},
                    "message_count": count,
                }
                for path, count in zip(self.relative_file_paths, counts, strict=False)
            ],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": os.environ.get("ROS_DISTRO", ""),
        }

    def to_yaml(self, *, top_level: bool = True) -> str:
        """YAML text; ``top_level=False`` gives the MCAP ``serialized_metadata`` form."""
        body = self.to_dict()
        data = {"rosbag2_bagfile_information": body} if top_level else body
        return str(yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False))


def write_metadata(bag_dir: Path, metadata: BagMetadata) -> None:
    """Atomically (re)write ``bag_dir/metadata.yaml``."""
    target = bag_dir / METADATA_FILE
    tmp = target.with_name(METADATA_FILE + ".tmp")
    tmp.write_text(metadata.to_yaml(), encoding="utf-8")
    os.replace(tmp, target)


def load_metadata_dict(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a metadata.yaml file.

    Raises:
        BagError: The file cannot be read or is not rosbag2 metadata.
    """
    try:
        loaded = yaml.load(path.read_text(encoding="utf-8"), Loader=_Loader)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        msg = f"{path}: cannot read bag metadata: {exc}"
        raise BagError(msg) from None
    info = loaded.get("rosbag2_bagfile_information") if isinstance(loaded, dict) else None
    if not isinstance(info, dict):
        msg = f"{path}: no 'rosbag2_bagfile_information' mapping; not rosbag2 metadata"
        raise BagError(msg)
    # The fields readers rely on must have their types; anything else is a damaged file.
    for key, kinds in (
        ("storage_identifier", (str,)),
        ("relative_file_paths", (list,)),
        ("topics_with_message_count", (list,)),
        ("custom_data", (dict, type(None))),
        ("compression_mode", (str, type(None))),
    ):
        if key in info and not isinstance(info[key], kinds):
            msg = f"{path}: cannot read bag metadata: {key} is a {type(info[key]).__name__}"
            raise BagError(msg)
    if not all(isinstance(n, str) for n in info.get("relative_file_paths") or []):
        msg = f"{path}: cannot read bag metadata: relative_file_paths holds a non-string"
        raise BagError(msg)
    return info


def topics_from_dict(info: Mapping[str, Any]) -> tuple[TopicRecord, ...]:
    """TopicRecords of a ``rosbag2_bagfile_information`` mapping (malformed entries skipped)."""
    out: list[TopicRecord] = []
    entries = info.get("topics_with_message_count")
    for entry in entries if isinstance(entries, list) else []:
        meta = entry.get("topic_metadata") if isinstance(entry, Mapping) else None
        if not isinstance(meta, Mapping) or "name" not in meta or "type" not in meta:
            continue
        try:
            qos = parse_qos(meta.get("offered_qos_profiles", []))
        except (BagError, TypeError, ValueError):
            qos = ()
        try:
            count = int(entry.get("message_count", 0))
        except (TypeError, ValueError):
            count = 0
        out.append(
            TopicRecord(
                name=str(meta["name"]),
                msgtype=str(meta["type"]),
                offered_qos_profiles=qos,
                type_description_hash=str(meta.get("type_description_hash", "")),
                serialization_format=str(meta.get("serialization_format", "cdr")),
                message_count=count,
            )
        )
    return tuple(out)
