"""Where the intact data of an MCAP file lies: its summary when that checks, else a record walk.

:func:`open_mcap` is what reading needs: a complete file whose footer and summary check
(summary CRC, chunk indexes inside the data section) is described by its summary alone, and
its chunks are checked one by one as they are read (:func:`read_chunk`). Any other file
(truncated, without a summary, or with a summary that does not check) is walked record by
record, every chunk checked on the way. :func:`survey_mcap` always walks, and also checks the
records outside chunks and the data-section CRC: it is what ``bag-repair`` trusts.

The walk tells a truncation (the file ends inside a record) from damage inside the file: a
record that does not check is skipped when its framing holds (its end is followed by a valid
record), and otherwise the walk resynchronises on the next offset where a chain of records
checks: records without a CRC (schemas, channels, metadata, message indexes, summary
records) count when followed by more such records up to a chunk whose header fields
agree with its length (its records are then checked as every chunk's are), an attachment
whose CRC checks, the footer or the end of the file; a schema, channel, metadata or message
index record whose fields fill it exactly also counts when damage follows it. A Message
record never belongs to such a chain, so the records inside an uncompressed chunk (schemas,
channels, messages) are never taken for loose records, and a chunked file's Message records
outside chunks count as damage: data that failed its chunk's CRC is never passed on.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np
import numpy.typing as npt
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_chunks import (
    RECORD_HEAD,
    ChunkHeader,
    ChunkRecords,
    RecordError,
    chunk_framed,
    chunk_records,
    decompress_chunk,
    parse_channel,
    parse_chunk_header,
    parse_message_indexes,
    parse_schema,
    parse_string_map,
)
from cberb_ros.bags.mcap_records import FOOTER_BYTES, MAGIC, MESSAGE_HEAD, Damage

# Records other than chunks and attachments larger than this are taken for damaged lengths.
_MAX_SMALL_RECORD = 64 << 20
_MAX_ATTACHMENT = 1 << 31
_WINDOW = 4 << 20
_KNOWN = frozenset(range(Opcode.HEADER, Opcode.DATA_END + 1))
_SUMMARY_OPS = frozenset(
    (
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT_INDEX,
        Opcode.STATISTICS,
        Opcode.METADATA_INDEX,
        Opcode.SUMMARY_OFFSET,
    )
)
# Opcodes a resynchronisation may land on (see the module docstring and _valid_at).
_CHAIN_OPS = frozenset(
    (
        Opcode.SCHEMA,
        Opcode.CHANNEL,
        Opcode.CHUNK,
        Opcode.MESSAGE_INDEX,
        Opcode.ATTACHMENT,
        Opcode.METADATA,
        Opcode.DATA_END,
        Opcode.FOOTER,
        *_SUMMARY_OPS,
    )
)
_RESYNC_OPS = tuple(sorted(_CHAIN_OPS))
# Longest chain of unprotected records accepted before a protected one (a bag's schemas
# and channels before its first chunk).
_MAX_CHAIN = 256


@dataclass
class ChunkEntry:
    """One chunk of a file: where it is and, when known, what it holds."""

    offset: int
    record_bytes: int
    start_ns: int
    end_ns: int
    index_offset: int = 0
    index_bytes: int = 0
    counts: dict[int, int] | None = None  # messages per channel; None: unknown
    channel_ids: frozenset[int] | None = None  # channels with messages in it; None: unknown
    verified: bool = False

    @property
    def end(self) -> int:
        """File offset just past the chunk record."""
        return self.offset + self.record_bytes


@dataclass
class McapSurvey:
    """What a file holds and where, with everything found damaged."""

    path: Path
    file_size: int
    complete: bool = False
    from_summary: bool = False
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ChunkEntry] = field(default_factory=list)
    loose: list[tuple[int, int]] = field(default_factory=list)  # ranges of top-level messages
    loose_counts: dict[int, int] = field(default_factory=dict)
    loose_time_ns: tuple[int, int] | None = None  # first and last log time of loose messages
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[tuple[int, int]] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    channel_message_counts: dict[int, int] = field(default_factory=dict)
    valid_bytes: int = 0
    truncation: str = ""
    summary_problem: str = ""

    @property
    def truncated(self) -> bool:
        """True when the file ends without its footer."""
        return not self.complete

    def topic(self, cid: int) -> str:
        """The topic of a channel id, or a placeholder naming the id."""
        ch = self.channels.get(cid)
        return ch.topic if ch else f"<channel {cid}>"

    def lost_by_topic(self, counts: dict[int, int] | None) -> dict[str, int] | None:
        """Per-channel counts as per-topic counts."""
        if counts is None:
            return None
        out: dict[str, int] = {}
        for cid, n in counts.items():
            out[self.topic(cid)] = out.get(self.topic(cid), 0) + n
        return out


def open_mcap(path: Path) -> McapSurvey:
    """The survey reading needs: from the summary when it checks, else from a walk.

    Raises:
        BagError: The file cannot be read or is not an MCAP file.
    """
    return _Surveyor(path).run(deep=False)


def survey_mcap(path: Path) -> McapSurvey:
    """A full walk of the file, every record checked (what repair relies on).

    Raises:
        BagError: The file cannot be read or is not an MCAP file.
    """
    return _Surveyor(path).run(deep=True)


@dataclass
class LoadedChunk:
    """A chunk as read and checked, or why it is damaged."""

    entry: ChunkEntry
    header: ChunkHeader | None = None
    records: ChunkRecords | None = None
    index: dict[int, npt.NDArray[np.uint64]] | None = None
    error: str = ""


def read_chunk(f: BinaryIO, entry: ChunkEntry) -> LoadedChunk:
    """Read one chunk (and its message index records) and check it."""
    out = LoadedChunk(entry)
    f.seek(entry.offset)
    contiguous = entry.index_bytes and entry.index_offset == entry.end
    want = entry.record_bytes + (entry.index_bytes if contiguous else 0)
    buf = f.read(want)
    if entry.index_bytes and not contiguous:
        f.seek(entry.index_offset)
        index_buf, index_at = f.read(entry.index_bytes), 0
    else:
        index_buf, index_at = buf, entry.record_bytes
    if entry.index_bytes:
        try:
            out.index = parse_message_indexes(index_buf, index_at, entry.index_bytes)
        except (RecordError, struct.error, ValueError):
            out.index = None  # the index is only a shortcut; the records decide
    try:
        if len(buf) < entry.record_bytes:
            raise RecordError("chunk cut short by the end of the file")
        header = parse_chunk_header(buf, 0, entry.offset)
        if header.record_bytes != entry.record_bytes:
            raise RecordError("chunk length disagrees with its index")
        out.header = header
        rel = header.data_offset - entry.offset
        data = decompress_chunk(header, memoryview(buf)[rel : rel + header.data_bytes])
        out.records = chunk_records(data, out.index)
    except RecordError as exc:
        out.error = str(exc)
    return out


def lost_counts(loaded: LoadedChunk) -> dict[int, int] | None:
    """Messages per channel of a damaged chunk, as its message index tells (None: no index)."""
    if loaded.index is not None:
        return {cid: int(e.shape[0]) for cid, e in loaded.index.items()}
    return loaded.entry.counts


# --- the surveyor ---------------------------------------------------------------------------


class _Surveyor:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.s = McapSurvey(path, 0)
        self._summary_schemas: dict[int, Schema] = {}
        self._summary_channels: dict[int, Channel] = {}
        self._summary_metadata: dict[str, dict[str, str]] = {}
        self._summary_crc_checked = False
        self._summary_chunks: set[int] | None = None
        self._summary_counts: dict[int, int] = {}
        self._first_op = 0
        self._resumed = 0

    def run(self, *, deep: bool) -> McapSurvey:
        try:
            with self.path.open("rb") as f:
                self.f = f
                self.size = f.seek(0, 2)
                self.s.file_size = self.size
                f.seek(0)
                head = f.read(len(MAGIC))
                if head != MAGIC[: len(head)]:
                    if not self._magic_damaged(head):
                        msg = (
                            f"{self.path}: not an MCAP file (starts with {head!r}, expected "
                            f"{MAGIC!r})"
                        )
                        raise BagError(msg)
                    self.s.damage.append(
                        Damage(self.path, 0, len(MAGIC), "records", "damaged magic", {})
                    )
                elif len(head) < len(MAGIC):
                    self.s.truncation = f"file ends inside the magic ({self.size} bytes)"
                    return self.s
                summary_ok = self._summary()
                if summary_ok and not deep:
                    self.s.from_summary = True
                    return self.s
                self._reset_for_walk(summary_ok)
                self._walk(deep=deep)
        except OSError as exc:
            msg = f"{self.path}: cannot read: {exc.strerror or exc}"
            raise BagError(msg) from None
        return self.s

    def _magic_damaged(self, head: bytes) -> bool:
        """An MCAP file whose opening magic is damaged: its close or a chain of records holds."""
        if len(head) < len(MAGIC):
            return False
        if self.size >= 2 * len(MAGIC) and self._read(self.size - len(MAGIC), 8) == MAGIC:
            return True
        return self._resync(len(MAGIC)) is not None

    def _reset_for_walk(self, summary_ok: bool) -> None:
        """A walk rebuilds what the summary said; a summary that checked is kept aside."""
        old = self.s
        self.s = McapSurvey(
            self.path, self.size, summary_problem=old.summary_problem, damage=list(old.damage)
        )
        if summary_ok:
            self._summary_schemas, self._summary_channels = old.schemas, old.channels
            self._summary_metadata = old.metadata
            self._summary_chunks = {c.offset for c in old.chunks}
            self._summary_counts = dict(old.channel_message_counts)

    # --- summary ----------------------------------------------------------------------------

    def _summary(self) -> bool:
        """Fill the survey from a summary that checks; False (and why) otherwise."""
        f, size = self.f, self.size
        tail_bytes = FOOTER_BYTES + len(MAGIC)
        if size < len(MAGIC) + tail_bytes:
            return False
        f.seek(size - tail_bytes)
        tail = f.read(tail_bytes)
        if tail[-len(MAGIC) :] != MAGIC or tail[:9] != struct.pack("<BQ", Opcode.FOOTER, 20):
            return False  # no footer: truncated
        self.s.complete = True
        summary_start, _offsets, crc = struct.unpack_from("<QQI", tail, 9)
        footer_at = size - tail_bytes
        if summary_start == 0:
            self.s.summary_problem = "no summary section"
            return False
        if not len(MAGIC) <= summary_start <= footer_at:
            self.s.summary_problem = f"footer points to a summary at byte {summary_start}"
            return False
        f.seek(summary_start)
        summary = f.read(footer_at - summary_start)
        if crc:
            computed = zlib.crc32(tail[:25], zlib.crc32(summary))
            self._summary_crc_checked = computed == crc
            if computed != crc:
                self.s.summary_problem = "summary CRC mismatch"
                self.s.damage.append(
                    Damage(self.path, summary_start, size, "summary", "summary CRC mismatch", {})
                )
                return False
        try:
            ok = self._parse_summary(summary, summary_start)
        except (RecordError, struct.error, ValueError) as exc:
            self.s.summary_problem = f"summary does not parse: {exc}"
            self.s.damage.append(
                Damage(self.path, summary_start, size, "summary", self.s.summary_problem, {})
            )
            return False
        return ok

    def _parse_summary(self, buf: bytes, base: int) -> bool:
        s = self.s
        chunks: list[ChunkEntry] = []
        metadata_at: list[tuple[int, int]] = []
        stats = False
        p = 0
        while p < len(buf):
            op, length = RECORD_HEAD.unpack_from(buf, p)
            q, end = p + 9, p + 9 + length
            if end > len(buf):
                raise RecordError(f"summary record at byte {base + p} overruns the summary")
            if op == Opcode.SCHEMA:
                schema = parse_schema(buf, q, end)
                s.schemas[schema.id] = schema
            elif op == Opcode.CHANNEL:
                channel = parse_channel(buf, q, end)
                s.channels[channel.id] = channel
            elif op == Opcode.CHUNK_INDEX:
                chunks.append(_parse_chunk_index(buf, q, end))
            elif op == Opcode.STATISTICS:
                s.channel_message_counts = _parse_statistics(buf, q, end)
                stats = True
            elif op == Opcode.METADATA_INDEX:
                offset, mlen = struct.unpack_from("<QQ", buf, q)
                metadata_at.append((offset, mlen))
            p = end
        data_end = base
        for c in chunks:
            if not (len(MAGIC) <= c.offset and c.end <= data_end):
                raise RecordError(f"chunk index points outside the data section ({c.offset})")
            if c.index_bytes and not (c.end <= c.index_offset <= data_end - c.index_bytes):
                raise RecordError(f"message index of the chunk at {c.offset} outside the data")
        if len({c.offset for c in chunks}) != len(chunks):
            raise RecordError("two chunk indexes name the same chunk")
        for offset, mlen in metadata_at:
            if len(MAGIC) <= offset and offset + mlen <= data_end:
                self.f.seek(offset)
                self._metadata_record(self.f.read(mlen), 0, mlen)
        total = sum(s.channel_message_counts.values())
        if not stats or (total and not chunks):
            self.s.summary_problem = "summary without statistics or chunk indexes"
            return False
        # Schema and Channel records in the summary are optional: when the ones the
        # messages need are only in the data section (inside chunks, say), a walk finds them.
        needed = {c for c, n in s.channel_message_counts.items() if n}
        for c in chunks:
            needed |= c.channel_ids or set()
        missing = needed - set(s.channels)
        missing_schemas = {ch.schema_id for ch in s.channels.values()} - set(s.schemas) - {0}
        if missing or missing_schemas:
            self.s.summary_problem = "summary without the schemas or channels of its messages"
            return False
        s.chunks = sorted(chunks, key=lambda c: c.offset)
        s.valid_bytes = self.size
        return True

    def _metadata_record(self, buf: bytes | memoryview, p: int, n: int) -> None:
        try:
            op, length = RECORD_HEAD.unpack_from(buf, p)
            if op != Opcode.METADATA or length + 9 != n:
                return
            name, q = _string(buf, p + 9, p + n)
            self.s.metadata[name] = parse_string_map(buf, q, p + n)
        except (RecordError, struct.error):
            return

    # --- walk -------------------------------------------------------------------------------

    def _read(self, at: int, n: int) -> bytes:
        self.f.seek(at)
        return self.f.read(n)

    def _walk(self, *, deep: bool) -> None:
        s, size = self.s, self.size
        p = len(MAGIC)
        previous: ChunkEntry | Damage | None = None
        in_summary = False
        data_end_crc: tuple[int, int] | None = None
        while True:
            s.valid_bytes = p
            if p == size:
                s.truncation = "" if s.complete else "clean record boundary"
                break
            head = self._read(p, 9)
            if len(head) < 9:
                if self._damage_or_truncation(p, f"file ends inside a record head at byte {p}"):
                    p = self._resumed
                    previous = s.damage[-1]
                    continue
                break
            op, length = RECORD_HEAD.unpack_from(head)
            end = p + 9 + length
            reason = ""
            if op not in _KNOWN and op < 0x80:
                reason = f"unknown record opcode 0x{op:02x} at byte {p}"
            elif end > size:
                reason = f"record at byte {p} runs past the end of the file ({length} bytes)"
                if self._damage_or_truncation(p, f"incomplete record at byte {p} ({reason})"):
                    p = self._resumed
                    previous = s.damage[-1]
                    continue
                break
            elif length > _max_length(op):
                reason = f"implausible length {length} of a 0x{op:02x} record at byte {p}"
            elif op >= 0x80 and not self._framing_holds(end):
                # An extension record is only taken as one when its length leads to a
                # record that checks; else it is a damaged byte where an opcode was.
                reason = f"record opcode 0x{op:02x} at byte {p} whose length leads nowhere"
            if reason:
                p = self._resync_after(p, reason)
                previous = s.damage[-1] if s.damage else None
                if p < 0:
                    break
                continue
            if p == len(MAGIC):
                self._first_op = op
            try:
                kept = self._record(op, p, end, length, previous, deep=deep)
            except RecordError as exc:
                # Content damaged; the framing holds if a valid record follows.
                reason = f"{_name(op)} record at byte {p}: {exc}"
                if op == Opcode.CHUNK and self._framing_holds(end):
                    s.damage.append(Damage(self.path, p, end, "chunk", reason))
                    previous = s.damage[-1]
                    p = end
                    continue
                if op != Opcode.CHUNK and self._framing_holds(end):
                    s.damage.append(Damage(self.path, p, end, _kind(op), reason, {}))
                    previous = s.damage[-1]
                    p = end
                    continue
                p = self._resync_after(p, reason)
                previous = s.damage[-1] if s.damage else None
                if p < 0:
                    break
                continue
            if op == Opcode.DATA_END:
                in_summary = True
                (crc,) = struct.unpack_from("<I", self._read(p + 9, 4))
                data_end_crc = (p, crc)
            if op == Opcode.FOOTER:
                if end + len(MAGIC) == size and self._read(end, len(MAGIC)) == MAGIC:
                    s.complete = True
                    s.valid_bytes = size
                    break
                reason = f"footer at byte {p} is not followed by the closing magic"
                p = self._resync_after(p, reason)
                if p < 0:
                    break
                continue
            if kept is not None:
                previous = kept
            elif op not in (Opcode.MESSAGE_INDEX,) and not in_summary:
                previous = None
            p = end
        self._finish(deep=deep, data_end_crc=data_end_crc)

    def _finish(self, *, deep: bool, data_end_crc: tuple[int, int] | None) -> None:
        s = self.s
        if deep:
            self._cross_check()
        # A summary under a CRC that checks outranks the unprotected data-section copies;
        # one without a CRC only fills what the data section lost.
        if self._summary_crc_checked:
            s.schemas.update(self._summary_schemas)
            s.channels.update(self._summary_channels)
        else:
            for sid, schema in self._summary_schemas.items():
                s.schemas.setdefault(sid, schema)
            for cid, channel in self._summary_channels.items():
                s.channels.setdefault(cid, channel)
        for name, meta in self._summary_metadata.items():
            s.metadata.setdefault(name, meta)
        if s.loose and (s.chunks or any(d.kind == "chunk" for d in s.damage)):
            # Writers of chunked files put every message in a chunk; a Message record
            # between chunks is a damaged record (a message index whose opcode changed,
            # say), not data: it carries no CRC to say otherwise.
            for a, b in s.loose:
                s.damage.append(
                    Damage(
                        self.path,
                        a,
                        b,
                        "records",
                        "message records outside the chunks of a chunked file",
                        None,
                    )
                )
            s.loose, s.loose_counts, s.loose_time_ns = [], {}, None
        counts: dict[int, int] = dict(s.loose_counts)
        for c in s.chunks:
            for cid, n in (c.counts or {}).items():
                counts[cid] = counts.get(cid, 0) + n
        s.channel_message_counts = counts
        for d in s.damage:
            d.messages_lost = s.lost_by_topic(d.lost_channels)
        if deep and data_end_crc is not None and data_end_crc[1] and not s.damage:
            at, crc = data_end_crc
            computed = 0
            self.f.seek(0)
            left = at
            while left:
                block = self.f.read(min(left, _WINDOW))
                if not block:
                    break
                computed = zlib.crc32(block, computed)
                left -= len(block)
            if computed != crc:
                s.damage.append(
                    Damage(
                        self.path,
                        0,
                        at,
                        "data",
                        "data section CRC mismatch outside the chunks (their CRCs check)",
                        {},
                    )
                )

    def _cross_check(self) -> None:
        """What a full walk can hold against a summary that parsed: every difference is damage."""
        s = self.s

        def note(start: int, end: int, kind: str, reason: str) -> None:
            s.damage.append(Damage(self.path, start, end, kind, reason, {}))

        if self._first_op != Opcode.HEADER:
            note(len(MAGIC), len(MAGIC), "records", "the file does not start with a header record")
        if self._summary_chunks is None:
            return
        walked = {c.offset for c in s.chunks}
        damaged = {d.start for d in s.damage if d.kind == "chunk"}
        recovered = False
        for offset in sorted(self._summary_chunks - walked - damaged):
            # The walk lost its way before this chunk; the summary (CRC-checked) knows it.
            if self._chunk_from_summary(offset):
                recovered = True
                continue
            d = Damage(
                self.path,
                offset,
                offset,
                "chunk",
                f"the summary indexes a chunk at byte {offset} that does not check there",
            )
            s.damage.append(d)
        if recovered:
            s.chunks.sort(key=lambda c: c.offset)
        if walked - self._summary_chunks:
            note(0, 0, "index", f"{len(walked - self._summary_chunks)} chunk(s) not in the summary")
        counts: dict[int, int] = dict(s.loose_counts)
        for c in s.chunks:
            for cid, n in (c.counts or {}).items():
                counts[cid] = counts.get(cid, 0) + n
        claimed = {k: v for k, v in self._summary_counts.items() if v}
        if not s.damage and claimed != {k: v for k, v in counts.items() if v}:
            note(0, 0, "index", "the summary's message counts disagree with the chunks")
        if self._summary_crc_checked:
            for sid, schema in self._summary_schemas.items():
                if sid in s.schemas and s.schemas[sid] != schema:
                    note(0, 0, "records", f"schema {sid} differs from its copy in the summary")
            for cid, channel in self._summary_channels.items():
                if cid in s.channels and s.channels[cid] != channel:
                    note(0, 0, "records", f"channel {cid} differs from its copy in the summary")

    def _chunk_from_summary(self, offset: int) -> bool:
        """Take the chunk at ``offset`` (named by the summary) if it checks."""
        head = self._read(offset, 9)
        if len(head) < 9 or not self._summary_crc_checked:
            return False
        op, length = RECORD_HEAD.unpack_from(head)
        end = offset + 9 + length
        if op != Opcode.CHUNK or end > self.size:
            return False
        before = len(self.s.damage)
        try:
            kept = self._record(op, offset, end, length, None, deep=True)
        except RecordError:
            return False
        if not isinstance(kept, ChunkEntry):
            del self.s.damage[before:]
            return False
        index = self._index_after(end)
        if index is not None:
            kept.index_offset = end
            kept.index_bytes = sum(15 + 16 * e.shape[0] for e in index.values())
        return True

    def _record(
        self,
        op: int,
        p: int,
        end: int,
        length: int,
        previous: ChunkEntry | Damage | None,
        *,
        deep: bool,
    ) -> ChunkEntry | Damage | None:
        """Take one record that framed correctly; RecordError when its content is bad."""
        s = self.s
        if op == Opcode.CHUNK:
            header = parse_chunk_header(self._read(p, min(end - p, 128)), 0, p)
            buf = self._read(p, end - p)
            entry = ChunkEntry(p, end - p, header.start_ns, header.end_ns)
            try:
                rel = header.data_offset - p
                data = decompress_chunk(header, memoryview(buf)[rel : rel + header.data_bytes])
                records = chunk_records(data, self._index_after(end))
            except RecordError as exc:
                damage = Damage(self.path, p, end, "chunk", f"chunk at byte {p}: {exc}")
                s.damage.append(damage)
                return damage
            for schema in records.schemas:
                s.schemas.setdefault(schema.id, schema)
            for channel in records.channels:
                s.channels.setdefault(channel.id, channel)
            entry.counts = {cid: len(sl) for cid, sl in records.messages.items()}
            entry.channel_ids = frozenset(entry.counts)
            if not records.index_agreed:
                s.damage.append(
                    Damage(
                        self.path,
                        end,
                        end,
                        "index",
                        f"message index of the chunk at byte {p} disagrees with it (rebuilt)",
                        {},
                    )
                )
            entry.verified = True
            if records.message_count:
                entry.start_ns, entry.end_ns = records.time_range()
                if (entry.start_ns, entry.end_ns) != (header.start_ns, header.end_ns):
                    s.damage.append(
                        Damage(
                            self.path,
                            p,
                            p,
                            "index",
                            f"time range in the header of the chunk at byte {p} disagrees with "
                            "its messages (rebuilt)",
                            {},
                        )
                    )
            s.chunks.append(entry)
            return entry
        if op == Opcode.MESSAGE_INDEX:
            body = self._read(p, end - p)
            index = parse_message_indexes(body, 0, end - p)
            if isinstance(previous, ChunkEntry):
                if previous.index_bytes == 0:
                    previous.index_offset = p
                previous.index_bytes = end - previous.index_offset
            elif isinstance(previous, Damage) and previous.kind == "chunk":
                lost = previous.lost_channels or {}
                for cid, e in index.items():
                    lost[cid] = lost.get(cid, 0) + int(e.shape[0])
                previous.lost_channels = lost
            return previous
        if op == Opcode.SCHEMA:
            schema = parse_schema(self._read(p + 9, length), 0, length)
            s.schemas.setdefault(schema.id, schema)
        elif op == Opcode.CHANNEL:
            channel = parse_channel(self._read(p + 9, length), 0, length)
            s.channels.setdefault(channel.id, channel)
        elif op == Opcode.MESSAGE:
            if length < MESSAGE_HEAD - 9:
                raise RecordError(f"message record of {length} bytes")
            cid, _, log = struct.unpack_from("<HIQ", self._read(p + 9, 14))
            s.loose_counts[cid] = s.loose_counts.get(cid, 0) + 1
            lo, hi = s.loose_time_ns or (log, log)
            s.loose_time_ns = (min(lo, log), max(hi, log))
            if s.loose and s.loose[-1][1] == p:
                s.loose[-1] = (s.loose[-1][0], end)
            else:
                s.loose.append((p, end))
        elif op == Opcode.HEADER:
            body = self._read(p + 9, length)
            profile, q = _string(body, 0, length)
            _string(body, q, length)  # the library; bytes after it are ignored
            s.profile = profile
        elif op == Opcode.METADATA:
            body = self._read(p, end - p)
            name, q = _string(body, 9, end - p)
            s.metadata[name] = parse_string_map(body, q, end - p)
        elif op == Opcode.ATTACHMENT:
            if deep:
                _check_attachment(self._read(p + 9, length))
            s.attachments.append((p, end))
        elif op == Opcode.DATA_END and length != 4:
            raise RecordError("data end record is not 4 bytes")
        elif op == Opcode.FOOTER and length != 20:
            raise RecordError("footer record is not 20 bytes")
        return None

    def _index_after(self, at: int) -> dict[int, npt.NDArray[np.uint64]] | None:
        """The Message Index records right after a chunk, as a shortcut for parsing it."""
        window = self._read(at, 1 << 16)
        p, out = 0, {}
        while len(window) - p >= 15 and window[p] == Opcode.MESSAGE_INDEX:
            (length,) = struct.unpack_from("<Q", window, p + 1)
            if p + 9 + length > len(window):
                break
            try:
                out.update(parse_message_indexes(window, p, 9 + length))
            except RecordError:
                return None
            p += 9 + length
        return out or None

    # --- damage and resynchronisation -------------------------------------------------------

    def _damage_or_truncation(self, p: int, why: str) -> bool:
        """A record cut by the end of the file: damage if a valid record follows, else the cut."""
        q = self._resync(p + 1)
        if q is None:
            self.s.truncation = why
            self.s.valid_bytes = p
            return False
        self.s.damage.append(Damage(self.path, p, q, "records", why))
        self._resumed = q
        return True

    def _resync_after(self, p: int, reason: str) -> int:
        """Skip damage starting at ``p``; the offset to resume at, or -1 (damage to the end)."""
        q = self._resync(p + 1)
        end = q if q is not None else self.size
        self.s.damage.append(Damage(self.path, p, end, "records", reason))
        if q is None:
            self.s.valid_bytes = p
            self.s.truncation = self.s.truncation or f"damage from byte {p} to the end: {reason}"
            return -1
        return q

    def _framing_holds(self, end: int) -> bool:
        """Whether the record after a damaged one starts where the damaged one's length says.

        One record that checks is enough here: the offset comes from a length field, not
        from a search (loose messages that follow are refused in a chunked file anyway).
        """
        return self._check_one(end)[0] in ("strong", "firm", "weak")

    def _resync(self, start: int) -> int | None:
        """The first offset at or after ``start`` where a record validates (see the module)."""
        for q in self._candidates(start):
            if self._valid_at(q, depth=0):
                return q
        return None

    def _candidates(self, start: int) -> Iterator[int]:
        ops = np.array(_RESYNC_OPS, np.uint8)
        at = start
        while at < self.size:
            stop = min(self.size, at + _WINDOW)
            window = np.frombuffer(self._read(at, stop - at), np.uint8)
            for h in np.flatnonzero(np.isin(window, ops)).tolist():
                yield at + h
            at = stop

    def _valid_at(self, q: int, depth: int) -> bool:
        """Whether a chain of records that check starts at ``q``.

        A Chunk whose header fields agree with its length, a Footer closing the file, an
        Attachment whose CRC checks, or the end of the file ends a chain (``strong``).
        Schema, Channel, Metadata and Message Index records whose fields fill them exactly
        (``firm``) count when followed by anything but a Message record; Data End and
        summary records (``weak``) when followed by a strong record, or by another record
        that checks and then damage. A Message record never belongs to a chain: inside an
        uncompressed chunk, Schema, Channel and Message records follow each other, so a
        chain found there meets a Message and fails (and a walk that strays into a chunk
        meets Message records outside chunks, which a chunked file never holds: damage).
        """
        kind, end = self._check_one(q)
        if kind == "strong":
            return True
        if kind not in ("firm", "weak") or depth >= _MAX_CHAIN:
            return False
        after, _ = self._check_one(end)
        if after == "strong":
            return True
        if after in ("firm", "weak"):
            return self._valid_at(end, depth + 1)
        # Damage follows. A record whose fields fill it exactly (a schema, a channel, a
        # metadata or message index record) frames on its own; a data end or summary
        # record only after another record that checks.
        return after == "bad" and (kind == "firm" or depth >= 1)

    def _check_one(self, q: int) -> tuple[str, int]:
        """``strong``, ``firm``, ``weak``, ``message`` or ``bad`` at ``q``, and the record's end."""
        if q == self.size:
            return "strong", q
        head = self._read(q, 128)
        if len(head) < 9:
            return "bad", q
        op, length = RECORD_HEAD.unpack_from(head)
        end = q + 9 + length
        if op == Opcode.MESSAGE:
            return "message", end
        if op not in _CHAIN_OPS or end > self.size or length > _max_length(op):
            return "bad", q
        try:
            if op == Opcode.CHUNK:
                # Its fields agree with its length (chunks never nest, so none is found
                # inside another); whether its records check is the walk's business.
                return ("strong" if chunk_framed(head, 0) else "bad"), end
            if op == Opcode.FOOTER:
                ok = length == 20 and end + len(MAGIC) == self.size
                return ("strong" if ok else "bad"), end
            if op == Opcode.ATTACHMENT:
                _check_attachment(self._read(q + 9, length))
                return "strong", end
            if op == Opcode.DATA_END and length != 4:
                return "bad", q
            if op == Opcode.MESSAGE_INDEX:
                if len(head) < 15 or struct.unpack_from("<I", head, 11)[0] + 6 != length:
                    return "bad", q
                parse_message_indexes(self._read(q, end - q), 0, end - q, exact=True)
            elif op == Opcode.METADATA:
                if struct.unpack_from("<I", head, 9)[0] > length:
                    return "bad", q
                body = self._read(q, end - q)
                _, r = _string(body, 9, end - q)
                parse_string_map(body, r, end - q, exact=True)
            elif op == Opcode.SCHEMA:
                parse_schema(self._read(q + 9, length), 0, length, exact=True)
            elif op == Opcode.CHANNEL:
                parse_channel(self._read(q + 9, length), 0, length, exact=True)
        except (RecordError, struct.error):
            return "bad", q
        firm = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.MESSAGE_INDEX)
        return ("firm" if op in firm else "weak"), end


def _max_length(op: int) -> int:
    if op == Opcode.CHUNK:
        return 1 << 40
    if op == Opcode.ATTACHMENT:
        return _MAX_ATTACHMENT
    return _MAX_SMALL_RECORD


def _name(op: int) -> str:
    try:
        return Opcode(op).name.lower().replace("_", " ")
    except ValueError:
        return f"0x{op:02x}"


def _kind(op: int) -> str:
    return "index" if op in (Opcode.MESSAGE_INDEX, *_SUMMARY_OPS) else "records"


def _string(buf: bytes | memoryview, p: int, end: int) -> tuple[str, int]:
    if end - p < 4:
        raise RecordError("string length cut short")
    (n,) = struct.unpack_from("<I", buf, p)
    if n > end - p - 4:
        raise RecordError("string overruns its record")
    try:
        return bytes(buf[p + 4 : p + 4 + n]).decode("utf-8"), p + 4 + n
    except UnicodeDecodeError:
        raise RecordError("string is not UTF-8") from None


def _check_attachment(body: bytes) -> None:
    """An attachment whose stored CRC (of all fields before it) checks."""
    p = 16
    _, p = _string(body, p, len(body))
    _, p = _string(body, p, len(body))
    if len(body) - p < 8:
        raise RecordError("attachment data length cut short")
    (n,) = struct.unpack_from("<Q", body, p)
    p += 8 + n
    if p + 4 > len(body):
        raise RecordError("attachment fields overrun the record")
    (crc,) = struct.unpack_from("<I", body, p)
    if crc and zlib.crc32(body[:p]) != crc:
        raise RecordError("attachment CRC mismatch")


def _parse_chunk_index(buf: bytes, p: int, end: int) -> ChunkEntry:
    start_ns, end_ns, offset, length = struct.unpack_from("<QQQQ", buf, p)
    (nmap,) = struct.unpack_from("<I", buf, p + 32)
    q = p + 36
    if nmap % 10 or q + nmap > end:
        raise RecordError("chunk index offsets map is malformed")
    pairs = [struct.unpack_from("<HQ", buf, q + i) for i in range(0, nmap, 10)]
    offsets = [o for _, o in pairs]
    q += nmap
    (index_bytes,) = struct.unpack_from("<Q", buf, q)
    _compression, q = _string(buf, q + 8, end)
    if q + 16 > end:
        raise RecordError("chunk index fields overrun the record")
    return ChunkEntry(
        offset=offset,
        record_bytes=length,
        start_ns=start_ns,
        end_ns=end_ns,
        index_offset=min(offsets) if offsets else 0,
        index_bytes=index_bytes if offsets else 0,
        # A writer that indexes messages lists every channel the chunk holds.
        channel_ids=frozenset(c for c, _ in pairs) if pairs else None,
    )


def _parse_statistics(buf: bytes, p: int, end: int) -> dict[int, int]:
    # message_count u64, schema u16, channel u32, attachment u32, metadata u32, chunk u32,
    # start u64, end u64, then map<u16, u64>.
    (nmap,) = struct.unpack_from("<I", buf, p + 42)
    q = p + 46
    if nmap % 10 or q + nmap > end:
        raise RecordError("statistics counts map is malformed")
    out = {}
    for i in range(0, nmap, 10):
        cid, n = struct.unpack_from("<HQ", buf, q + i)
        out[cid] = n
    return out


__all__ = [
    "ChunkEntry",
    "LoadedChunk",
    "McapSurvey",
    "lost_counts",
    "open_mcap",
    "read_chunk",
    "survey_mcap",
]
