"""Repair a bag: keep every intact chunk, drop what is damaged, rebuild index and metadata.

Each .mcap of the bag is walked record by record (:func:`cberb_ros.bags.mcap_survey.
survey_mcap`): every chunk is checked (header, decompression, size, CRC, records) and so is
every record outside chunks. A file that is complete, undamaged and indexed is left as it
is. Any other file is rewritten: header, schemas and channels (their ids kept), every
intact chunk copied byte for byte (compression kept; only its header's time range is
recomputed from its messages, since that part carries no CRC), fresh message indexes,
loose messages, intact metadata and attachments, then a new summary and footer. The
original is kept as ``<name>.mcap.damaged``. ``metadata.yaml`` is rebuilt from what the
files hold, keeping QoS, type hashes and ``custom_data`` of the old one when it is readable
(else ``custom_data`` from the files' ``rosbag2`` metadata record). Repairing a repaired bag
changes nothing.
"""

from __future__ import annotations

import dataclasses
import os
import re
import struct
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt
import yaml
from mcap.records import Channel

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_chunks import RecordError, chunk_records
from cberb_ros.bags.mcap_records import Damage
from cberb_ros.bags.mcap_survey import ChunkEntry, McapSurvey, read_chunk, survey_mcap
from cberb_ros.bags.mcap_writer import McapStreamWriter
from cberb_ros.bags.metadata import (
    METADATA_FILE,
    BagMetadata,
    TopicRecord,
    dump_qos,
    load_metadata_dict,
    parse_qos,
    topics_from_dict,
    write_metadata,
)
from cberb_ros.bags.reader import Truncation


@dataclass(frozen=True)
class FileRepair:
    """What repair found in one .mcap file and what it did."""

    path: Path
    rewritten: bool
    damage: tuple[Damage, ...] = ()
    truncation: Truncation | None = None
    messages_per_topic: Mapping[str, int] = field(default_factory=dict)

    @property
    def damaged_chunks(self) -> int:
        """Chunks dropped because they did not check."""
        return sum(1 for d in self.damage if d.kind == "chunk")

    @property
    def messages_lost(self) -> dict[str, int] | None:
        """Messages lost per topic, as the message indexes tell (None: some did not tell)."""
        out: dict[str, int] = {}
        for d in self.damage:
            if d.messages_lost is None:
                return None
            for topic, n in d.messages_lost.items():
                out[topic] = out.get(topic, 0) + n
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (``cberb bag-repair --json``, ``files``)."""
        return {
            "file": str(self.path),
            "rewritten": self.rewritten,
            "damaged_chunks": self.damaged_chunks,
            "messages_lost": self.messages_lost,
            "byte_ranges": [d.as_dict() for d in self.damage],
            "truncation": str(self.truncation) if self.truncation else None,
            "messages": dict(self.messages_per_topic),
        }


@dataclass(frozen=True)
class RepairReport:
    """Outcome of :func:`repair_bag`."""

    path: Path
    messages_per_topic: Mapping[str, int]
    rewritten_files: tuple[Path, ...] = ()
    damaged_files: tuple[Path, ...] = ()
    truncations: tuple[Truncation, ...] = field(default=())
    files: tuple[FileRepair, ...] = ()
    metadata_problem: str = ""
    # Per topic, the messages the bag's old metadata.yaml said it held (None: no such file).
    expected_per_topic: Mapping[str, int] | None = None

    @property
    def message_count(self) -> int:
        """Messages in the repaired bag."""
        return sum(self.messages_per_topic.values())

    @property
    def messages_lost(self) -> tuple[dict[str, int] | None, str]:
        """Messages repair could not keep, per topic (only topics that lost some), and whence.

        Against the old metadata.yaml where there was one: it counts what was written before
        a cut, which neither the dropped chunks' indexes nor a truncated file's (absent)
        summary tell. Else the message indexes of the dropped chunks (None: some did not tell).
        """
        if self.expected_per_topic is not None:
            lost = {
                topic: n - self.messages_per_topic.get(topic, 0)
                for topic, n in self.expected_per_topic.items()
                if n > self.messages_per_topic.get(topic, 0)
            }
            return lost, "metadata.yaml"
        total: dict[str, int] = {}
        for f in self.files:
            per_file = f.messages_lost
            if per_file is None:
                return None, "message indexes"
            for topic, n in per_file.items():
                total[topic] = total.get(topic, 0) + n
        return {t: n for t, n in total.items() if n}, "message indexes"

    @property
    def was_damaged(self) -> bool:
        """True if any .mcap had to be rewritten or metadata.yaml was missing or wrong."""
        return bool(self.rewritten_files) or bool(self.metadata_problem)


@dataclass
class _FileState:
    path: Path
    counts: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    # Per topic: schema name, channel metadata, message encoding.
    channels: dict[str, tuple[str, Mapping[str, str], str]] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    custom_data: dict[str, str] | None = None

    def saw(self, topic: str, n: int, start_ns: int, end_ns: int) -> None:
        self.counts[topic] += n
        if n:
            self.start_ns = start_ns if self.start_ns is None else min(self.start_ns, start_ns)
            self.end_ns = end_ns if self.end_ns is None else max(self.end_ns, end_ns)


def repair_bag(path: str | Path) -> RepairReport:
    """Make a damaged or interrupted bag directory valid again; see the module docstring.

    Raises:
        BagError: ``path`` is not a directory or holds no .mcap file.
    """
    bag = Path(path)
    if not bag.is_dir():
        msg = f"{bag}: not a bag directory"
        raise BagError(msg)
    old, problem = _old_metadata(bag)
    storage = old.get("storage_identifier") if old is not None else None
    if storage == "sqlite3" or (
        old is None and list(bag.glob("*.db3")) and not list(bag.glob("*.mcap"))
    ):
        from cberb_ros.bags.repair_sqlite import repair_sqlite_bag

        return repair_sqlite_bag(bag, old, problem)
    files = _storage_files(bag, old)
    declared = {t.name: t for t in topics_from_dict(old)} if old else {}
    states: list[_FileState] = []
    reports: list[FileRepair] = []
    pending: list[tuple[Path, Path, McapStreamWriter]] = []
    for file in files:
        survey = survey_mcap(file)
        state = _FileState(file, custom_data=_custom_from_records(survey.metadata))
        truncation = None
        if survey.truncated:
            truncation = Truncation(
                file,
                survey.file_size,
                survey.valid_bytes,
                sum(survey.channel_message_counts.values()),
                survey.truncation or "clean record boundary",
            )
        _ros2_schema_damage(survey)
        if _intact(survey):
            damage: tuple[Damage, ...] = ()
            _count_intact(survey, state)
        else:
            tmp = file.with_name(file.name + ".repairing")
            tmp.unlink(missing_ok=True)
            writer = McapStreamWriter(tmp, library="cberb_ros repair_bag", profile="ros2")
            damage = tuple(survey.damage) + _rewrite(survey, writer, state, declared)
            pending.append((file, tmp, writer))
        states.append(state)
        reports.append(
            FileRepair(file, not _intact(survey), damage, truncation, dict(state.counts))
        )
    metadata = _rebuild_metadata(old, states)
    if not problem and old is not None and not same_content(old, metadata):
        problem = (
            f"{bag / METADATA_FILE}: its topics, types, encodings, QoS, counts or files "
            "disagree with the files"
        )
    # Originals are replaced only once every rewritten file is complete on disk.
    rewritten: list[Path] = []
    damaged: list[Path] = []
    for file, tmp, writer in pending:
        writer.add_metadata("rosbag2", {"serialized_metadata": metadata.to_yaml(top_level=False)})
        writer.finish()
        target = free_name(file.with_name(file.name + ".damaged"))
        os.replace(file, target)
        os.replace(tmp, file)
        rewritten.append(file)
        damaged.append(target)
    if problem or rewritten:
        write_metadata(bag, metadata)  # else it says what the files hold: left as it is
    return RepairReport(
        path=bag,
        messages_per_topic={t.name: t.message_count for t in metadata.topics},
        rewritten_files=tuple(rewritten),
        damaged_files=tuple(damaged),
        truncations=tuple(r.truncation for r in reports if r.truncation),
        files=tuple(reports),
        metadata_problem=problem,
        expected_per_topic={t.name: t.message_count for t in declared.values()}
        if old is not None
        else None,
    )


# Schema encodings of the ros2 profile (and the ones rosbag2 readers take besides).
ROS2_SCHEMA_ENCODINGS = ("ros2msg", "ros2idl", "omgidl", "")


def _ros2_schema_damage(survey: McapSurvey) -> None:
    """Under the ``ros2`` profile, a schema of another encoding is a damaged record.

    The profile gives every schema a ROS 2 encoding, and rosbag2 readers stop at any other;
    a Schema record carries no CRC, so an encoding name that is not one of them is taken
    for damage (the schema is dropped, and its channels are linked as a lost schema's
    are). Under any other profile every encoding name is valid.
    """
    if survey.profile != "ros2":
        return
    for sid, schema in sorted(survey.schemas.items()):
        if schema.encoding not in ROS2_SCHEMA_ENCODINGS:
            reason = (
                f"schema {sid} ({schema.name}): encoding {schema.encoding!r} under the ros2 "
                f"profile (allowed: {', '.join(repr(e) for e in ROS2_SCHEMA_ENCODINGS)})"
            )
            survey.damage.append(Damage(survey.path, 0, 0, "records", reason, {}, {}))
            del survey.schemas[sid]


def _intact(survey: McapSurvey) -> bool:
    """Complete and nothing damaged: such a file reads in full and is never rewritten.

    A summary is optional in MCAP (so are its statistics and chunk indexes), and so is
    the ``ros2`` profile: neither makes a file damaged.
    """
    return survey.complete and not survey.damage


def _count_intact(survey: McapSurvey, state: _FileState) -> None:
    for ch in survey.channels.values():
        schema = survey.schemas.get(ch.schema_id)
        state.channels[ch.topic] = (
            schema.name if schema else "",
            dict(ch.metadata),
            ch.message_encoding,
        )
        state.counts[ch.topic] += 0
    for c in survey.chunks:
        for cid, n in (c.counts or {}).items():
            state.saw(survey.topic(cid), n, c.start_ns, c.end_ns)
    lo, hi = survey.loose_time_ns or (0, 0)
    for cid, n in survey.loose_counts.items():
        state.saw(survey.topic(cid), n, lo, hi)


_QOS_KEYS = frozenset(
    (
        "history",
        "depth",
        "reliability",
        "durability",
        "deadline",
        "lifespan",
        "liveliness",
        "liveliness_lease_duration",
        "avoid_ros_namespace_conventions",
    )
)


# Scalars of a rosbag2 QoS profile as rosbag2 writes them: YAML 1.1 and 1.2 readers (PyYAML,
# ruamel) must read the same value, so no sexagesimal or other exotic spellings.
_QOS_SCALAR = re.compile(r"^\s*(?:- )?\s*([a-z_]+):\s*(\S*)\s*$")
_QOS_NUMBER_KEYS = frozenset(("depth", "sec", "nsec"))


def _qos_text_ok(text: str) -> bool:
    """Whether channel metadata's ``offered_qos_profiles`` is what rosbag2 readers expect."""
    if not text.strip():
        return True
    for line in text.splitlines():
        m = _QOS_SCALAR.match(line)
        if m is None:
            return False
        key, value = m.groups()
        if key in _QOS_NUMBER_KEYS and not re.fullmatch(r"-?\d+", value):
            return False
        if key == "avoid_ros_namespace_conventions" and value not in ("true", "false"):
            return False
        # Enum names (version 9) or their numbers (rosbag2 before version 9).
        if key not in _QOS_NUMBER_KEYS and value and not re.fullmatch(r"[a-z_]+|\d+", value):
            return False
    try:
        value = yaml.safe_load(text)
        parse_qos(value)
    except (yaml.YAMLError, BagError):
        return False
    if not isinstance(value, list):
        return False
    for item in value:
        if not isinstance(item, dict) or set(item) != _QOS_KEYS:
            return False
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            t = item[key]
            if not (isinstance(t, dict) and set(t) == {"sec", "nsec"}):
                return False
            if not all(isinstance(v, int) for v in t.values()):
                return False
        if not isinstance(item["depth"], int):
            return False
    return True


def _checked_metadata(
    survey: McapSurvey, cid: int, meta: Mapping[str, str], declared: TopicRecord | None
) -> tuple[dict[str, str], list[Damage]]:
    """Channel metadata with a damaged QoS entry replaced (metadata.yaml's copy) or dropped.

    A missing entry is filled from metadata.yaml when that declares QoS for the topic:
    rosbag2 readers match a file's channels to metadata.yaml's topics by their QoS.
    """
    out = dict(meta)
    text = out.get("offered_qos_profiles")
    if text is None:
        if declared is not None and declared.offered_qos_profiles:
            out["offered_qos_profiles"] = dump_qos(declared.offered_qos_profiles)
            reason = f"channel {cid}: no offered_qos_profiles (metadata.yaml's copy written)"
            return out, [Damage(survey.path, 0, 0, "records", reason, {}, {})]
        return out, []
    if _qos_text_ok(text):
        return out, []
    if declared is not None and declared.offered_qos_profiles:
        out["offered_qos_profiles"] = dump_qos(declared.offered_qos_profiles)
        how = "replaced by metadata.yaml's"
    else:
        del out["offered_qos_profiles"]
        how = "dropped"
    reason = f"channel {cid}: offered_qos_profiles does not parse ({how})"
    return out, [Damage(survey.path, 0, 0, "records", reason, {}, {})]


def _checked_schema(
    survey: McapSurvey, cid: int, ch: Channel, declared: TopicRecord | None
) -> tuple[int | None, list[Damage]]:
    """The schema id a channel is written with; None drops it (its messages are lost).

    A channel record outside chunks has no CRC of its own: a damaged schema id shows as a
    schema the file does not hold, or, under the ros2 profile, as a CDR channel with none
    (schema 0, which rosbag2 readers refuse). Such a channel is linked to the schema of
    the type metadata.yaml declares for its topic, when the file holds one of that name.
    """
    if ch.schema_id in survey.schemas:
        return ch.schema_id, []
    if not ch.schema_id and not (survey.profile == "ros2" and ch.message_encoding == "cdr"):
        return 0, []  # schemaless, as the profile allows
    what = f"schema {ch.schema_id}, not in the file" if ch.schema_id else "no schema"
    if declared is not None:
        same = [sid for sid, sc in survey.schemas.items() if sc.name == declared.msgtype]
        if len(same) == 1:
            reason = (
                f"channel {cid} ({ch.topic}): {what}; linked to schema {same[0]} "
                f"({declared.msgtype}, the type metadata.yaml declares)"
            )
            return same[0], [Damage(survey.path, 0, 0, "records", reason, {}, {})]
    return None, []


def _rewrite(
    survey: McapSurvey,
    writer: McapStreamWriter,
    state: _FileState,
    declared: Mapping[str, TopicRecord],
) -> tuple[Damage, ...]:
    """Copy everything intact of ``survey.path`` into ``writer``; returns further losses."""
    for sid, kept in sorted(survey.schemas.items()):
        writer.add_schema(kept.name, kept.encoding, bytes(kept.data), schema_id=sid)
    known: dict[int, str] = {}
    lost: list[Damage] = []
    for cid, ch in sorted(survey.channels.items()):
        schema_id, problems = _checked_schema(survey, cid, ch, declared.get(ch.topic))
        lost += problems
        if schema_id is None:
            continue  # no schema to give it: readers refuse such a channel
        meta, problems = _checked_metadata(survey, cid, ch.metadata, declared.get(ch.topic))
        lost += problems
        writer.add_channel(ch.topic, ch.message_encoding, schema_id, meta, channel_id=cid)
        known[cid] = ch.topic
        schema = survey.schemas.get(schema_id)
        state.channels[ch.topic] = (schema.name if schema else "", meta, ch.message_encoding)
        state.counts[ch.topic] += 0
    items: list[ChunkEntry | tuple[int, int]] = [*survey.chunks, *survey.loose]
    items.sort(key=lambda it: it.offset if isinstance(it, ChunkEntry) else it[0])
    with survey.path.open("rb") as f:
        for item in items:
            if isinstance(item, ChunkEntry):
                lost += _copy_chunk(survey, f, item, writer, known, state)
            else:
                lost += _copy_loose(survey, f, item, writer, known, state)
    for name, data in survey.metadata.items():
        if name != "rosbag2":
            writer.add_metadata(name, data)
    return tuple(lost)


def _unknown_channels(
    survey: McapSurvey, where: tuple[int, int], counts: Mapping[int, int]
) -> list[Damage]:
    if not counts:
        return []
    ids = ", ".join(str(c) for c in sorted(counts))
    return [
        Damage(
            survey.path,
            where[0],
            where[1],
            "records",
            f"messages of channel(s) {ids}, whose Channel or Schema record is lost",
            dict(counts),
            survey.lost_by_topic(dict(counts)),
        )
    ]


def _copy_chunk(
    survey: McapSurvey,
    f: BinaryIO,
    entry: ChunkEntry,
    writer: McapStreamWriter,
    known: Mapping[int, str],
    state: _FileState,
) -> list[Damage]:
    loaded = read_chunk(f, entry)
    if loaded.records is None or loaded.header is None:
        # Checked by the walk a moment ago: the file changed since.
        return [Damage(survey.path, entry.offset, entry.end, "chunk", loaded.error, None, None)]
    records, header = loaded.records, loaded.header
    unknown = {c: len(s) for c, s in records.messages.items() if c not in known and len(s)}
    if unknown:
        # Its messages cannot all be kept under their channels: re-chunk the ones that can.
        for cid in sorted(set(records.messages) - set(unknown)):
            _add_messages(writer, records.data, cid, records.messages[cid], known, state)
        return _unknown_channels(survey, (entry.offset, entry.end), unknown)
    index: dict[int, npt.NDArray[np.uint64]] = {}
    for cid, s in records.messages.items():
        if len(s):
            index[cid] = np.column_stack([s.log_time_ns, s.record_offsets]).astype(np.uint64)
            state.saw(known[cid], len(s), int(s.log_time_ns[0]), int(s.log_time_ns[-1]))
    start_ns, end_ns = records.time_range()
    rel = header.data_offset - entry.offset
    f.seek(entry.offset + rel)
    stored = f.read(header.data_bytes)
    writer.add_chunk(
        start_ns=start_ns,
        end_ns=end_ns,
        compression=header.compression,
        stored=stored,
        uncompressed_size=header.uncompressed_size,
        uncompressed_crc=header.crc,
        index=index,
    )
    return []


def _add_messages(
    writer: McapStreamWriter,
    data: bytes,
    cid: int,
    s: Any,
    known: Mapping[int, str],
    state: _FileState,
) -> None:
    for off, log in zip(s.record_offsets.tolist(), s.log_time_ns.tolist(), strict=True):
        (length,) = struct.unpack_from("<Q", data, off + 1)
        seq, _, publish = struct.unpack_from("<IQQ", data, off + 11)
        writer.add_message(
            cid, log, data[off + 31 : off + 9 + length], publish_time_ns=publish, sequence=seq
        )
    if len(s):
        state.saw(known[cid], len(s), int(s.log_time_ns[0]), int(s.log_time_ns[-1]))


def _copy_loose(
    survey: McapSurvey,
    f: BinaryIO,
    where: tuple[int, int],
    writer: McapStreamWriter,
    known: Mapping[int, str],
    state: _FileState,
) -> list[Damage]:
    f.seek(where[0])
    data = f.read(where[1] - where[0])
    try:
        records = chunk_records(data)
    except RecordError as exc:
        return [Damage(survey.path, where[0], where[1], "records", str(exc), None, None)]
    unknown = {c: len(s) for c, s in records.messages.items() if c not in known and len(s)}
    for cid in sorted(set(records.messages) - set(unknown)):
        _add_messages(writer, data, cid, records.messages[cid], known, state)
    writer.flush()
    return _unknown_channels(survey, where, unknown)


def _old_metadata(bag: Path) -> tuple[dict[str, Any] | None, str]:
    """The old metadata.yaml, and what is wrong with it ("" when readable)."""
    meta = bag / METADATA_FILE
    if not meta.exists():
        return None, f"{meta}: missing"
    try:
        return load_metadata_dict(meta), ""
    except BagError as exc:
        return None, str(exc)  # a damaged metadata.yaml is exactly what repair replaces


def _storage_files(bag: Path, old: Mapping[str, Any] | None) -> list[Path]:
    if old is not None and old.get("storage_identifier") not in (None, "mcap"):
        msg = (
            f"{bag}: storage {old.get('storage_identifier')!r}; bag-repair repairs MCAP "
            "and sqlite3 storage only"
        )
        raise BagError(msg)
    listed = [bag / PurePath(str(n)).name for n in (old or {}).get("relative_file_paths") or []]
    found = sorted(bag.glob("*.mcap"))
    files = [f for f in listed if f.exists()] + [f for f in found if f not in listed]
    if not files:
        msg = f"{bag}: no .mcap file to repair"
        raise BagError(msg)
    return files


def free_name(path: Path) -> Path:
    candidate, n = path, 1
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.{n}")
        n += 1
    return candidate


def _custom_from_records(records: Mapping[str, Mapping[str, str]]) -> dict[str, str] | None:
    text = records.get("rosbag2", {}).get("serialized_metadata", "")
    try:
        info = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None
    custom = info.get("custom_data") if isinstance(info, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else None


def same_content(old: Mapping[str, Any], new: BagMetadata) -> bool:
    """Whether the old metadata.yaml says what the rebuilt one says (files, topics, counts)."""
    try:
        old_topics = {t.name: (t.msgtype, t.message_count) for t in topics_from_dict(old)}
        old_files = [PurePath(str(n)).name for n in old.get("relative_file_paths") or []]
    except (TypeError, ValueError, AttributeError):
        return False
    new_topics = {t.name: (t.msgtype, t.message_count) for t in new.topics}
    if old_topics != new_topics or old_files != list(new.relative_file_paths):
        return False
    # What rosbag2 readers match a file's channels by: the encoding and the QoS.
    old_match = {
        t.name: (t.serialization_format, t.offered_qos_profiles) for t in topics_from_dict(old)
    }
    return old_match == {
        t.name: (t.serialization_format, t.offered_qos_profiles) for t in new.topics
    }


def _rebuild_metadata(old: Mapping[str, Any] | None, states: list[_FileState]) -> BagMetadata:
    """metadata.yaml from the files' contents, keeping what the old one knew."""
    declared = {t.name: t for t in topics_from_dict(old)} if old else {}
    counts: dict[str, int] = dict.fromkeys(declared, 0)
    seen: dict[str, tuple[str, Mapping[str, str], str]] = {}
    for state in states:
        for topic, n in state.counts.items():
            counts[topic] = counts.get(topic, 0) + n
        for topic, channel in state.channels.items():
            seen.setdefault(topic, channel)
    topics = []
    for name, count in counts.items():
        schema_name, meta, encoding = seen.get(name, ("", {}, "cdr"))
        try:
            qos = parse_qos(meta.get("offered_qos_profiles", ""))
        except BagError:
            qos = ()
        text = meta.get("offered_qos_profiles", "") if qos else ""
        if name in declared:
            # The files' QoS, encoding and type win: rosbag2 readers match channels to
            # topics by them, literally, so the channel's own spelling goes into
            # metadata.yaml, and a channel without QoS metadata gets none there either.
            record = declared[name]
            if name in seen:
                record = dataclasses.replace(
                    record, offered_qos_profiles=qos, qos_yaml=text, serialization_format=encoding
                )
            if schema_name and schema_name != record.msgtype:
                record = dataclasses.replace(record, msgtype=schema_name)
            topics.append(dataclasses.replace(record, message_count=count))
        else:
            topics.append(
                TopicRecord(
                    name,
                    schema_name,
                    qos,
                    meta.get("topic_type_hash", ""),
                    serialization_format=encoding,
                    message_count=count,
                    qos_yaml=text,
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


__all__ = ["FileRepair", "RepairReport", "repair_bag"]
