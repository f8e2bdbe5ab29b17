"""Repair a bag whose recording was interrupted (truncated .mcap, stale metadata.yaml)."""

from __future__ import annotations

import dataclasses
import os
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_indexed import McapSummary, read_summary
from cberb_ros.bags.mcap_scan import McapScan, probe_mcap
from cberb_ros.bags.mcap_writer import McapStreamWriter
from cberb_ros.bags.metadata import (
    METADATA_FILE,
    BagMetadata,
    TopicRecord,
    load_metadata_dict,
    parse_qos,
    topics_from_dict,
    write_metadata,
)
from cberb_ros.bags.reader import Truncation


@dataclass(frozen=True)
class RepairReport:
    """Outcome of :func:`repair_bag`."""

    path: Path
    messages_per_topic: Mapping[str, int]
    rewritten_files: tuple[Path, ...] = ()
    damaged_files: tuple[Path, ...] = ()
    truncations: tuple[Truncation, ...] = field(default=())

    @property
    def message_count(self) -> int:
        """Messages in the repaired bag."""
        return sum(self.messages_per_topic.values())

    @property
    def was_damaged(self) -> bool:
        """True if any .mcap had to be rewritten."""
        return bool(self.rewritten_files)


@dataclass
class _FileState:
    path: Path
    counts: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    channels: dict[str, tuple[str, Mapping[str, str]]] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    custom_data: dict[str, str] | None = None


def repair_bag(path: str | Path) -> RepairReport:
    """Make an interrupted bag directory valid again.

    Every .mcap without a footer is read up to its last intact record and rewritten
    with index and summary; the original is kept as ``<name>.mcap.damaged``. Intact
    files are left alone. ``metadata.yaml`` is rebuilt from what the files hold (topics,
    counts, start time, duration), keeping QoS, type hashes and ``custom_data`` of the
    old metadata.yaml when it is readable. Repairing a repaired bag changes nothing.

    Raises:
        BagError: ``path`` is not a directory or holds no .mcap file.
    """
    bag = Path(path)
    if not bag.is_dir():
        msg = f"{bag}: not a bag directory"
        raise BagError(msg)
    old = _old_metadata(bag)
    files = _storage_files(bag, old)
    states: list[_FileState] = []
    rewritten: list[Path] = []
    damaged: list[Path] = []
    truncations: list[Truncation] = []
    writers: list[tuple[Path, Path, McapStreamWriter]] = []
    for file in files:
        state = _FileState(file)
        summary = _intact_summary(file)
        if summary is not None:
            for cid, ch in summary.channels.items():
                state.channels[ch.topic] = (ch.schema_name, ch.metadata)
                state.counts[ch.topic] += summary.channel_message_counts.get(cid, 0)
            if sum(state.counts.values()):
                state.start_ns, state.end_ns = summary.message_start_ns, summary.message_end_ns
        else:
            tmp = file.with_name(file.name + ".repairing")
            tmp.unlink(missing_ok=True)
            writer = McapStreamWriter(tmp, library="cberb_ros repair_bag")
            scan = _copy_intact(file, writer, state)
            writers.append((file, tmp, writer))
            truncations.append(
                Truncation(
                    file,
                    scan.file_size,
                    scan.valid_bytes,
                    sum(state.counts.values()),
                    scan.error or ("complete" if scan.complete else ""),
                )
            )
        states.append(state)
    metadata = _rebuild_metadata(old, states)
    # Originals are replaced only once every rewritten file is complete on disk.
    for file, tmp, writer in writers:
        writer.add_metadata("rosbag2", {"serialized_metadata": metadata.to_yaml(top_level=False)})
        writer.finish()
        target = _free_name(file.with_name(file.name + ".damaged"))
        os.replace(file, target)
        os.replace(tmp, file)
        rewritten.append(file)
        damaged.append(target)
    write_metadata(bag, metadata)
    return RepairReport(
        path=bag,
        messages_per_topic={t.name: t.message_count for t in metadata.topics},
        rewritten_files=tuple(rewritten),
        damaged_files=tuple(damaged),
        truncations=tuple(truncations),
    )


def _intact_summary(file: Path) -> McapSummary | None:
    """Summary of a complete, indexed file; None if the file needs rewriting."""
    try:
        summary = read_summary(file) if probe_mcap(file) else None
    except BagError:
        return None
    return summary if summary is not None and summary.indexed else None


def _old_metadata(bag: Path) -> dict[str, Any] | None:
    meta = bag / METADATA_FILE
    if not meta.exists():
        return None
    try:
        return load_metadata_dict(meta)
    except BagError:
        return None  # a damaged metadata.yaml is exactly what repair replaces


def _storage_files(bag: Path, old: Mapping[str, Any] | None) -> list[Path]:
    listed = [bag / PurePath(str(n)).name for n in (old or {}).get("relative_file_paths") or []]
    found = sorted(bag.glob("*.mcap"))
    files = [f for f in listed if f.exists()] + [f for f in found if f not in listed]
    if not files:
        msg = f"{bag}: no .mcap file to repair"
        raise BagError(msg)
    return files


def _free_name(path: Path) -> Path:
    candidate, n = path, 1
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.{n}")
        n += 1
    return candidate


def _copy_intact(src: Path, writer: McapStreamWriter, state: _FileState) -> McapScan:
    """Stream every intact record of ``src`` into ``writer``; returns the finished scan."""
    scan = McapScan(src)
    schema_ids: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    for record in scan:
        if isinstance(record, Message):
            cid = channel_ids.get(record.channel_id)
            if cid is None:
                continue  # a message whose channel record did not survive
            writer.add_message(
                cid,
                record.log_time,
                record.data,
                publish_time_ns=record.publish_time,
                sequence=record.sequence,
            )
            state.counts[topics[cid]] += 1
            t = record.log_time
            state.start_ns = t if state.start_ns is None else min(state.start_ns, t)
            state.end_ns = t if state.end_ns is None else max(state.end_ns, t)
        elif isinstance(record, Schema) and record.id not in schema_ids:
            schema_ids[record.id] = writer.add_schema(
                record.name, record.encoding, bytes(record.data)
            )
            schema_names[record.id] = record.name
        elif isinstance(record, Channel) and record.id not in channel_ids:
            new_id = writer.add_channel(
                record.topic,
                record.message_encoding,
                schema_ids.get(record.schema_id, 0),
                record.metadata,
            )
            channel_ids[record.id] = new_id
            topics[new_id] = record.topic
            state.channels[record.topic] = (
                schema_names.get(record.schema_id, ""),
                dict(record.metadata),
            )
            state.counts[record.topic] += 0
        elif isinstance(record, Metadata) and record.name == "rosbag2":
            state.custom_data = _custom_from_serialized(record.metadata)
    writer.flush()
    return scan


def _custom_from_serialized(record: Mapping[str, str]) -> dict[str, str] | None:
    try:
        info = yaml.safe_load(record.get("serialized_metadata", ""))
    except yaml.YAMLError:
        return None
    custom = info.get("custom_data") if isinstance(info, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else None


def _rebuild_metadata(old: Mapping[str, Any] | None, states: list[_FileState]) -> BagMetadata:
    """metadata.yaml from the files' contents, keeping what the old one knew."""
    declared = {t.name: t for t in topics_from_dict(old)} if old else {}
    counts: dict[str, int] = dict.fromkeys(declared, 0)
    seen: dict[str, tuple[str, Mapping[str, str]]] = {}
    for state in states:
        for topic, n in state.counts.items():
            counts[topic] = counts.get(topic, 0) + n
        for topic, channel in state.channels.items():
            seen.setdefault(topic, channel)
    topics = []
    for name, count in counts.items():
        if name in declared:
            topics.append(dataclasses.replace(declared[name], message_count=count))
        else:
            schema_name, meta = seen[name]
            topics.append(
                TopicRecord(
                    name,
                    schema_name,
                    parse_qos(meta.get("offered_qos_profiles", "")),
                    meta.get("topic_type_hash", ""),
                    message_count=count,
                )
            )
    starts = [s.start_ns for s in states if s.start_ns is not None]
    ends = [s.end_ns for s in states if s.end_ns is not None]
    start = min(starts) if starts else 0
    custom = old.get("custom_data") if old else None
    if not isinstance(custom, dict):
        custom = next((s.custom_data for s in states if s.custom_data), None) or {}
    return BagMetadata(
        relative_file_paths=tuple(s.path.name for s in states),
        topics=tuple(topics),
        starting_time_ns=start,
        duration_ns=max(ends) - start if ends else 0,
        custom_data={str(k): str(v) for k, v in custom.items()},
        file_message_counts=tuple(sum(s.counts.values()) for s in states),
    )
