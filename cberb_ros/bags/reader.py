"""Read rosbag2 bags (MCAP or sqlite3, any writer) or bare .mcap files, chunk by chunk.

MCAP files are read by this package's own chunk reader (:mod:`cberb_ros.bags.mcap_survey`):
chunks compressed with zstd or lz4 or not at all, any chunk size, every chunk checked (size,
CRC, records) before its messages are passed on, messages sliced out in bulk through the
message index. A truncated file is read up to its last intact record and a damaged chunk is
skipped; ``truncations`` and ``damage`` say what was lost. Storage the chunk reader does not
handle (sqlite3, rosbag2's file or message compression) is read through ``rosbags``.

:meth:`BagReader.iter_batches` streams the messages: one step per chunk, each with the
messages of the wanted topics as one batch per topic, so a long bag is read in flat memory;
:meth:`BagReader.read_messages` collects them per topic.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from cberb_ros.bags.cdr import split_rows
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.lifecycle import Closing
from cberb_ros.bags.mcap_chunks import ChunkRecords, RecordError, chunk_records
from cberb_ros.bags.mcap_records import Damage, McapChannel, channels_from, order_by_time
from cberb_ros.bags.mcap_survey import ChunkEntry, McapSurvey, lost_counts, open_mcap, read_chunk
from cberb_ros.bags.metadata import (
    METADATA_FILE,
    QosProfile,
    load_metadata_dict,
    parse_qos,
    topics_from_dict,
)
from cberb_ros.bags.payloads import Payloads
from cberb_ros.bags.sqlite_storage import SqliteBag

# Messages per step when a storage gives no chunks of its own (sqlite3 through rosbags).
ROSBAGS_BATCH = 65_536
STORAGES = ("mcap", "sqlite3")


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = "cdr"  # the message encoding; any other is read as bytes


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
    """Serialised messages of one topic, ordered by log time (ties in file order).

    ``publish_time_ns`` and ``sequence`` are the MCAP records' fields (None where the
    storage keeps none: sqlite3).
    """

    topic: str
    msgtype: str
    log_time_ns: npt.NDArray[np.int64]
    payloads: list[bytes]
    publish_time_ns: npt.NDArray[np.int64] | None = None
    sequence: npt.NDArray[np.uint32] | None = None

    def __len__(self) -> int:
        """Number of messages."""
        return len(self.payloads)


@dataclass(frozen=True, eq=False)
class MessageBatch:
    """Messages of one topic from one step of a stream, ordered by log time.

    ``payloads`` is an ``(N, size)`` uint8 array when the messages share a length (the
    bulk decoders take it as it is), else a list of byte strings.
    """

    topic: str
    log_time_ns: npt.NDArray[np.int64]
    payloads: Payloads
    publish_time_ns: npt.NDArray[np.int64] | None = None
    sequence: npt.NDArray[np.uint32] | None = None

    def __len__(self) -> int:
        """Number of messages."""
        return int(self.log_time_ns.size)


@dataclass(frozen=True)
class ReadStep:
    """One step of :meth:`BagReader.iter_batches`: a chunk's batches, and the topics ended.

    ``ended`` lists the wanted topics that have no messages after this step (known from the
    chunk indexes, or from the counts), so a consumer can stop waiting for them.
    """

    batches: tuple[MessageBatch, ...] = ()
    ended: tuple[str, ...] = ()


@dataclass
class _File:
    path: Path
    survey: McapSurvey
    channels: dict[int, McapChannel] = field(default_factory=dict)


class BagReader(Closing):
    """Open a bag directory (MCAP or sqlite3 storage) or a bare .mcap file.

    Opening reads metadata.yaml and each file's summary; a file without a usable summary
    (truncated, or damaged there) is walked once, chunk by chunk, to find what is intact.
    ``metadata_problem`` is set when metadata.yaml is missing or unreadable: the .mcap files
    of the directory are then read as they are.

    Raises:
        BagError: Missing path, empty directory, not a bag, not an MCAP file, or a storage
            that cannot be read.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._info: dict[str, Any] | None = None
        self.metadata_problem = ""
        self.storage = "mcap"
        self._rosbags = False
        self._sqlite: SqliteBag | None = None
        files = self._resolve_files()
        self._files: list[_File] = []
        self._found_damage: list[Damage] = []
        self.topics: dict[str, TopicInfo]
        if self._rosbags and self.storage == "sqlite3" and not self._compressed:
            self._sqlite = SqliteBag(files)
            self._rosbags = False
            self._paths = files
            self.topics = self._topics_from_sqlite(self._sqlite)
            return
        if self._rosbags:
            self.topics = self._topics_from_rosbags()
            self._paths = files
            return
        self._paths = files
        for f in files:
            survey = open_mcap(f)
            self._files.append(_File(f, survey, channels_from(survey.schemas, survey.channels)))
        self.truncations = tuple(
            Truncation(
                e.path,
                e.survey.file_size,
                e.survey.valid_bytes,
                sum(e.survey.channel_message_counts.values()),
                e.survey.truncation,
            )
            for e in self._files
            if e.survey.truncated
        )
        self.topics = self._topics_from_files()

    truncations: tuple[Truncation, ...] = ()
    _compressed = False

    @property
    def files(self) -> tuple[Path, ...]:
        """The storage files of the bag."""
        return tuple(self._paths)

    @property
    def truncated(self) -> bool:
        """True if any file was truncated (only recovered messages are visible)."""
        return bool(self.truncations)

    @property
    def damage(self) -> tuple[Damage, ...]:
        """Damage found so far: at open, and in the chunks read since."""
        return tuple(d for e in self._files for d in e.survey.damage) + tuple(self._found_damage)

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
            BagError: A topic is not in the bag.
        """
        names = self._check_topics(topics)
        times: dict[str, list[npt.NDArray[np.int64]]] = {t: [] for t in names}
        payloads: dict[str, list[bytes]] = {t: [] for t in names}
        publish: dict[str, list[npt.NDArray[np.int64]] | None] = {t: [] for t in names}
        sequence: dict[str, list[npt.NDArray[np.uint32]] | None] = {t: [] for t in names}
        for step in self.iter_batches(names):
            for batch in step.batches:
                t = batch.topic
                times[t].append(batch.log_time_ns)
                rows = batch.payloads
                payloads[t].extend(
                    split_rows(rows) if isinstance(rows, np.ndarray) else [bytes(r) for r in rows]
                )
                pub, seq = publish[t], sequence[t]
                publish[t] = None if pub is None or batch.publish_time_ns is None else pub
                sequence[t] = None if seq is None or batch.sequence is None else seq
                if publish[t] is not None and batch.publish_time_ns is not None:
                    publish[t].append(batch.publish_time_ns)  # type: ignore[union-attr]
                if sequence[t] is not None and batch.sequence is not None:
                    sequence[t].append(batch.sequence)  # type: ignore[union-attr]
        out = {}
        for topic in names:
            log = np.concatenate(times[topic]) if times[topic] else np.zeros(0, np.int64)
            order = np.argsort(log, kind="stable")
            rows_in = payloads[topic]
            pubs, seqs = publish[topic], sequence[topic]
            out[topic] = RawMessages(
                topic,
                self.topics[topic].msgtype,
                log[order],
                [rows_in[i] for i in order.tolist()],
                np.concatenate(pubs)[order] if pubs else None,
                np.concatenate(seqs)[order] if seqs else None,
            )
        return out

    def iter_batches(self, topics: Collection[str] | None = None) -> Iterator[ReadStep]:
        """Stream the messages of ``topics`` (all when None), one step per chunk.

        Damaged chunks are skipped and added to :attr:`damage`.

        Raises:
            BagError: A topic is not in the bag, or a file cannot be read.
        """
        names = self._check_topics(topics)
        if self._rosbags:
            yield from self._iter_rosbags(names)
            return
        if self._sqlite is not None:
            yield from self._iter_sqlite(self._sqlite, names)
            return
        wanted = set(names)
        last = self._last_steps(wanted)
        if absent := tuple(t for t in names if last[t] is None):
            yield ReadStep((), absent)
        for fi, entry in enumerate(self._files):
            cids = {cid for cid, ch in entry.channels.items() if ch.topic in wanted}
            items = _file_items(entry.survey)
            try:
                with entry.path.open("rb") as f:
                    for k, item in enumerate(items):
                        batches: tuple[MessageBatch, ...] = ()
                        if isinstance(item, ChunkEntry):
                            if item.channel_ids is None or cids & item.channel_ids:
                                batches = self._chunk_batches(entry, f, item, cids)
                        else:
                            batches = self._loose_batches(entry, f, item, cids)
                        ended = tuple(t for t, pos in last.items() if pos == (fi, k))
                        if batches or ended:
                            yield ReadStep(batches, ended)
            except OSError as exc:
                msg = f"{entry.path}: cannot read: {exc.strerror or exc}"
                raise BagError(msg) from None

    def require_encoding(
        self, topics: Collection[str], command: str, encoding: str = "cdr"
    ) -> None:
        """Refuse, in one line, a topic that ``command`` needs decoded but is not ``encoding``.

        Raises:
            BagError: The first such topic, with its encoding.
        """
        for t in topics:
            found = self.topics[t].serialization_format
            if found != encoding:
                msg = (
                    f"{self.path}: {command} decodes {encoding} messages; topic {t} has "
                    f"message encoding {found!r}"
                )
                raise BagError(msg)

    def read_custom_data(self) -> dict[str, str]:
        """``custom_data`` of metadata.yaml (or of the MCAP ``rosbag2`` metadata record)."""
        if self._info is not None:
            return _str_dict(self._info.get("custom_data"))
        for entry in self._files:
            text = entry.survey.metadata.get("rosbag2", {}).get("serialized_metadata")
            if text:
                try:
                    info = yaml.safe_load(text)
                except yaml.YAMLError:
                    continue
                if isinstance(info, dict):
                    return _str_dict(info.get("custom_data"))
        return {}

    def close(self) -> None:
        """Nothing is held open between calls; kept for the context manager."""

    # --- internals ------------------------------------------------------------------

    def _check_topics(self, topics: Collection[str] | None) -> list[str]:
        names = list(self.topics) if topics is None else list(topics)
        if unknown := [t for t in names if t not in self.topics]:
            msg = f"{self.path}: no topic {unknown!r} (topics: {sorted(self.topics)})"
            raise BagError(msg)
        return names

    def _resolve_files(self) -> list[Path]:
        path = self.path
        if not path.exists():
            msg = f"{path}: no such bag (neither a directory nor a file)"
            raise BagError(msg)
        if not path.is_dir():
            if path.suffix == ".db3":
                msg = f"{path}: a sqlite3 file is read through its bag directory (metadata.yaml)"
                raise BagError(msg)
            return [path]
        meta = path / METADATA_FILE
        repair = f"run `cberb bag-repair {path}` to rebuild it from the .mcap files"
        if meta.exists():
            try:
                self._info = load_metadata_dict(meta)
            except BagError as exc:
                self.metadata_problem = f"{exc}; {repair}"
            else:
                return self._files_from_metadata(meta)
        files = sorted(path.glob("*.mcap"))
        if files:
            if not self.metadata_problem:
                self.metadata_problem = f"{path}: no {METADATA_FILE}; {repair}"
            return files
        if self.metadata_problem:
            raise BagError(self.metadata_problem.split("; run")[0] + " and no .mcap file")
        if not any(path.iterdir()):
            msg = f"{path}: empty directory, not a bag"
            raise BagError(msg)
        msg = f"{path}: not a bag (no {METADATA_FILE} and no .mcap file)"
        raise BagError(msg)

    def _files_from_metadata(self, meta: Path) -> list[Path]:
        assert self._info is not None
        storage = self._info.get("storage_identifier")
        if storage not in STORAGES:
            msg = f"{meta}: storage {storage!r} is not supported ({', '.join(STORAGES)})"
            raise BagError(msg)
        self.storage = str(storage)
        mode = str(self._info.get("compression_mode") or "").lower()
        self._compressed = mode not in ("", "none")
        self._rosbags = storage != "mcap" or self._compressed
        names = self._info.get("relative_file_paths") or []
        files = [self.path / PurePath(str(n)).name for n in names]
        if missing := [str(f) for f in files if not f.exists()]:
            msg = (
                f"{self.path}: metadata.yaml lists missing storage files {missing}; "
                f"run `cberb bag-repair {self.path}` to rebuild it from the .mcap files"
            )
            raise BagError(msg)
        return files

    def _topics_from_files(self) -> dict[str, TopicInfo]:
        """Topics from metadata.yaml and the files' channels; counts from the files."""
        declared = {t.name: t for t in topics_from_dict(self._info)} if self._info else {}
        counts: dict[str, int] = dict.fromkeys(declared, 0)
        found: dict[str, McapChannel] = {}
        for entry in self._files:
            for cid, ch in entry.channels.items():
                found.setdefault(ch.topic, ch)
                n = entry.survey.channel_message_counts.get(cid, 0)
                counts[ch.topic] = counts.get(ch.topic, 0) + n
        topics = {}
        for name, count in counts.items():
            if name in declared:
                d = declared[name]
                topics[name] = TopicInfo(
                    name,
                    d.msgtype,
                    count,
                    d.offered_qos_profiles,
                    d.type_description_hash,
                    found[name].message_encoding if name in found else d.serialization_format,
                )
            else:
                ch = found[name]
                try:
                    qos = parse_qos(ch.metadata.get("offered_qos_profiles", ""))
                except BagError:
                    qos = ()
                topics[name] = TopicInfo(
                    name,
                    ch.schema_name,
                    count,
                    qos,
                    ch.metadata.get("topic_type_hash", ""),
                    ch.message_encoding,
                )
        return topics

    def _last_steps(self, wanted: set[str]) -> dict[str, tuple[int, int] | None]:
        """Per topic, the (file, item) after which it has no messages; None: no item has it.

        A chunk whose channels are unknown (no message index) may hold any topic.
        """
        last: dict[str, tuple[int, int] | None] = dict.fromkeys(wanted)
        for fi, entry in enumerate(self._files):
            topic_of = {cid: ch.topic for cid, ch in entry.channels.items()}
            for k, item in enumerate(_file_items(entry.survey)):
                ids = item.channel_ids if isinstance(item, ChunkEntry) else item[2]
                topics = wanted if ids is None else {topic_of.get(c, "") for c in ids} & wanted
                for t in topics:
                    last[t] = (fi, k)
        return last

    def _chunk_batches(
        self, entry: _File, f: Any, chunk: ChunkEntry, cids: set[int]
    ) -> tuple[MessageBatch, ...]:
        loaded = read_chunk(f, chunk)
        if loaded.records is None:
            lost = lost_counts(loaded)
            damage = Damage(
                entry.path,
                chunk.offset,
                chunk.end,
                "chunk",
                f"chunk at byte {chunk.offset}: {loaded.error}",
                lost,
                entry.survey.lost_by_topic(lost),
            )
            self._found_damage.append(damage)
            return ()
        records = loaded.records
        return _batches(entry, records, cids)

    def _loose_batches(
        self, entry: _File, f: Any, item: tuple[int, int, frozenset[int]], cids: set[int]
    ) -> tuple[MessageBatch, ...]:
        start, end, ids = item
        if not cids & ids:
            return ()
        f.seek(start)
        data = f.read(end - start)
        try:
            records = chunk_records(data)
        except RecordError:
            return ()  # the walk at open parsed these; a file changed since
        return _batches(entry, records, cids)

    # --- sqlite3 storage, read from its tables ------------------------------------------------

    def _topics_from_sqlite(self, bag: SqliteBag) -> dict[str, TopicInfo]:
        """Topics as the files hold them; metadata.yaml's QoS only where a file has none."""
        declared = {t.name: t for t in topics_from_dict(self._info)} if self._info else {}
        topics = {}
        for name, t in bag.topics.items():
            try:
                qos = parse_qos(t.offered_qos_profiles) if t.offered_qos_profiles else ()
            except BagError:
                qos = ()
            d = declared.get(name)
            topics[name] = TopicInfo(
                name,
                t.msgtype,
                t.message_count,
                qos or (d.offered_qos_profiles if d else ()),
                t.type_description_hash or (d.type_description_hash if d else ""),
                t.serialization_format,
            )
        return topics

    def _iter_sqlite(self, bag: SqliteBag, names: list[str]) -> Iterator[ReadStep]:
        left = {t: self.topics[t].message_count for t in names}
        if ended := tuple(t for t, n in left.items() if n == 0):
            yield ReadStep((), ended)
        for topic, times, rows in bag.iter_rows(names):
            left[topic] -= len(times)
            merged = order_by_time(np.array(times, np.int64), rows)
            batch = MessageBatch(topic, merged.log_time_ns, merged.payloads)
            yield ReadStep((batch,), (topic,) if left[topic] == 0 else ())

    # --- rosbags storage ------------------------------------------------------------------

    def _open_rosbags(self) -> Any:
        from rosbags.rosbag2 import Reader

        try:
            reader = Reader(self.path)
            reader.open()
        except Exception as exc:  # rosbags: ReaderError, FileNotFoundError, sqlite errors...
            msg = f"{self.path}: not a readable rosbag2 bag ({self.storage}): {exc}"
            raise BagError(msg) from None
        return reader

    def _topics_from_rosbags(self) -> dict[str, TopicInfo]:
        reader = self._open_rosbags()
        try:
            declared = {t.name: t for t in topics_from_dict(self._info)} if self._info else {}
            topics = {}
            for name, info in reader.topics.items():
                d = declared.get(name)
                topics[name] = TopicInfo(
                    name,
                    info.msgtype or "",
                    info.msgcount,
                    d.offered_qos_profiles if d else (),
                    d.type_description_hash if d else "",
                    d.serialization_format if d else "cdr",
                )
        finally:
            reader.close()
        return topics

    def _iter_rosbags(self, names: list[str]) -> Iterator[ReadStep]:
        reader = self._open_rosbags()
        try:
            wanted = set(names)
            conns = [c for c in reader.connections if c.topic in wanted]
            left = {t: self.topics[t].message_count for t in names}
            ended = [t for t, n in left.items() if n == 0]
            times: dict[str, list[int]] = {t: [] for t in names}
            rows: dict[str, list[bytes]] = {t: [] for t in names}
            pending = 0
            try:
                for conn, t, data in reader.messages(connections=conns):
                    times[conn.topic].append(t)
                    rows[conn.topic].append(bytes(data))
                    left[conn.topic] -= 1
                    if left[conn.topic] == 0:
                        ended.append(conn.topic)
                    pending += 1
                    if pending >= ROSBAGS_BATCH:
                        yield _rosbags_step(times, rows, ended)
                        ended, pending = [], 0
            except Exception as exc:  # rosbags raises its own errors on a broken storage
                msg = f"{self.path}: {self.storage} storage cannot be read: {exc}"
                raise BagError(msg) from None
            done = [t for t in names if t not in ended and left[t] > 0]
            yield _rosbags_step(times, rows, [*ended, *done])
        finally:
            reader.close()


def _batches(entry: _File, records: ChunkRecords, cids: set[int]) -> tuple[MessageBatch, ...]:
    """One batch per wanted channel with messages in ``records``."""
    out = []
    for cid in sorted(cids & set(records.messages)):
        s = records.messages[cid]
        if len(s) and cid in entry.channels:
            out.append(
                MessageBatch(
                    entry.channels[cid].topic,
                    s.log_time_ns,
                    records.payloads(cid),
                    records.publish_times(cid),
                    records.sequences(cid),
                )
            )
    return tuple(out)


def _rosbags_step(
    times: dict[str, list[int]], rows: dict[str, list[bytes]], ended: list[str]
) -> ReadStep:
    batches = []
    for topic in times:
        if times[topic]:
            log = np.array(times[topic], np.int64)
            merged = order_by_time(log, rows[topic])
            batches.append(MessageBatch(topic, merged.log_time_ns, merged.payloads))
            times[topic].clear()
            rows[topic] = []
    return ReadStep(tuple(batches), tuple(ended))


def _file_items(survey: McapSurvey) -> list[ChunkEntry | tuple[int, int, frozenset[int]]]:
    """Chunks and runs of top-level messages of a file, in file order."""
    items: list[ChunkEntry | tuple[int, int, frozenset[int]]] = list(survey.chunks)
    if survey.loose:
        ids = frozenset(survey.loose_counts)
        items += [(a, b, ids) for a, b in survey.loose]
        items.sort(key=lambda it: it.offset if isinstance(it, ChunkEntry) else it[0])
    return items


def read_bag(path: str | Path, topics: Collection[str] | None = None) -> dict[str, RawMessages]:
    """Raw messages of a bag in one call; see :class:`BagReader`."""
    with BagReader(path) as reader:
        return reader.read_messages(topics)


def _str_dict(value: Any) -> dict[str, str]:
    if not isinstance(value, Mapping):
        return {}
    return {str(k): str(v) for k, v in value.items()}


__all__ = [
    "ROSBAGS_BATCH",
    "BagReader",
    "MessageBatch",
    "RawMessages",
    "ReadStep",
    "TopicInfo",
    "Truncation",
    "read_bag",
]
