"""Chunked, indexed MCAP writer for bulk batches of messages.

The writer builds Message records for a whole batch in one numpy operation and emits a
Chunk (plus its Message Index records) each time roughly ``chunk_size_bytes`` of records
are pending, or before a message would stretch the pending chunk over more than
``chunk_duration_ns`` of log time, flushing the file after every chunk. A chunk is then a
time window across the topics written in it, so a damaged chunk costs one window of each
topic, never a whole topic; a process killed mid-recording loses at most the pending
chunk, and everything before it is complete records.
Structural records (header, schema, channel, summary, footer) are serialised with the
``mcap`` package's record classes.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import INDEX_HEAD, MAGIC, MESSAGE_HEAD
from cberb_ros.bags.payloads import BytesLike, as_matrix

DEFAULT_CHUNK_SIZE_BYTES = 64 * 1024
DEFAULT_CHUNK_DURATION_NS = 500_000_000  # a chunk spans at most 0.5 s of log time
_CHUNK_HEAD = struct.Struct("<BQQQQII")  # opcode, length, start, end, size, crc, len('')
_U64_MAX = 2**64 - 1


def _message_dtype(payload_bytes: int) -> np.dtype[np.void]:
    """Packed dtype of one Message record carrying a fixed-size payload."""
    return np.dtype(
        {
            "names": ["op", "length", "channel_id", "sequence", "log_time", "publish_time"],
            "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"],
            "offsets": [0, 1, 9, 11, 15, 23],
            "itemsize": MESSAGE_HEAD + payload_bytes,
        }
    )


@dataclass
class _Pending:
    """Records waiting for the next chunk, and where each one starts inside it."""

    parts: list[BytesLike] = field(default_factory=list)
    nbytes: int = 0
    count: int = 0
    # Per channel: (log_time_ns, offset-in-chunk) arrays of bulk batches ...
    bulk: dict[int, list[tuple[npt.NDArray[np.uint64], npt.NDArray[np.uint64]]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    # ... and (channel_id, log_time_ns, offset) of single messages.
    single: list[tuple[int, int, int]] = field(default_factory=list)
    start_ns: int = _U64_MAX
    end_ns: int = 0


class McapStreamWriter:
    """Chunked, indexed MCAP writer for bulk batches (lifecycle: add..., flush, finish).

    Args:
        path: File to create; it must not exist.
        chunk_size_bytes: Uncompressed size at which a chunk is closed and flushed.
        chunk_duration_ns: Longest log-time span of one chunk (None: size alone).
        profile: MCAP profile (``ros2`` for rosbag2).
        library: Writer identification stored in the header.
    """

    def __init__(
        self,
        path: Path,
        *,
        chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
        chunk_duration_ns: int | None = DEFAULT_CHUNK_DURATION_NS,
        profile: str = "ros2",
        library: str = "cberb_ros",
    ) -> None:
        if chunk_size_bytes < 1:
            msg = f"chunk_size_bytes {chunk_size_bytes} must be >= 1"
            raise BagError(msg)
        if chunk_duration_ns is not None and chunk_duration_ns < 1:
            msg = f"chunk_duration_ns {chunk_duration_ns}; allowed: >= 1 ns or None"
            raise BagError(msg)
        self._chunk_duration = chunk_duration_ns
        self.path = path
        try:
            self._file: BinaryIO = path.open("xb")
        except OSError as exc:
            msg = f"{path}: cannot create MCAP file: {exc.strerror or exc}"
            raise BagError(msg) from None
        self._chunk_size = chunk_size_bytes
        self._pos = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._sequence: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._pending = _Pending()
        self.channel_message_counts: dict[int, int] = {}
        self.message_start_ns = _U64_MAX
        self.message_end_ns = 0
        self.flushed_message_count = 0
        self._finished = False
        builder = RecordBuilder()
        Header(profile=profile, library=library).write(builder)
        self._write(MAGIC + builder.end())
        self._file.flush()

    @property
    def message_count(self) -> int:
        """Messages accepted so far (flushed or pending)."""
        return sum(self.channel_message_counts.values())

    def add_schema(
        self, name: str, encoding: str, data: bytes, *, schema_id: int | None = None
    ) -> int:
        """Register a schema and write it at once; returns its id.

        ``schema_id`` keeps a given id (repair copies chunks that refer to it); by default
        the next free one.
        """
        self._check_open()
        sid = max(self._schemas, default=0) + 1 if schema_id is None else schema_id
        if sid in self._schemas or not 0 < sid < 2**16:
            msg = f"{self.path}: schema id {sid} taken or out of range"
            raise BagError(msg)
        schema = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._schemas[sid] = schema
        self._write_record(schema)
        return schema.id

    def add_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str],
        *,
        channel_id: int | None = None,
    ) -> int:
        """Register a channel and write it at once; returns its id (``channel_id`` kept)."""
        self._check_open()
        cid = max(self._channels, default=0) + 1 if channel_id is None else channel_id
        if cid in self._channels or not 0 <= cid < 2**16:
            msg = f"{self.path}: channel id {cid} taken or out of range"
            raise BagError(msg)
        channel = Channel(
            id=cid,
            topic=topic,
            message_encoding=message_encoding,
            metadata=dict(metadata),
            schema_id=schema_id,
        )
        self._channels[channel.id] = channel
        self._sequence[channel.id] = 0
        self.channel_message_counts[channel.id] = 0
        self._write_record(channel)
        return channel.id

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        self._check_open()
        offset = self._pos
        self._write_record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._pos - offset, name=name)
        )

    def add_message(
        self,
        channel_id: int,
        log_time_ns: int,
        data: BytesLike,
        *,
        publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append one message to the pending chunk."""
        self._check_channel(channel_id)
        if not 0 <= log_time_ns <= _U64_MAX:
            msg = f"log_time_ns {log_time_ns} outside the MCAP range [0, 2**64)"
            raise BagError(msg)
        seq = self._sequence[channel_id] if sequence is None else sequence
        self._sequence[channel_id] = (seq + 1) & 0xFFFFFFFF
        if self._outside_window(log_time_ns):
            self.flush()
        pend = self._pending
        head = struct.pack(
            "<BQHIQQ",
            Opcode.MESSAGE,
            22 + len(data),
            channel_id,
            seq & 0xFFFFFFFF,
            log_time_ns,
            log_time_ns if publish_time_ns is None else publish_time_ns,
        )
        pend.single.append((channel_id, log_time_ns, pend.nbytes))
        pend.parts += (head, data)
        pend.nbytes += len(head) + len(data)
        pend.count += 1
        pend.start_ns = min(pend.start_ns, log_time_ns)
        pend.end_ns = max(pend.end_ns, log_time_ns)
        self._count(channel_id, 1, log_time_ns, log_time_ns)
        if pend.nbytes >= self._chunk_size:
            self.flush()

    def add_messages(
        self,
        channel_id: int,
        log_time_ns: npt.ArrayLike,
        payloads: Sequence[BytesLike] | npt.NDArray[np.uint8],
    ) -> None:
        """Append a batch of one channel; ``log_time_ns`` is also the publish time.

        Args:
            channel_id: Registered channel.
            log_time_ns: Shape (N,), nanoseconds, >= 0.
            payloads: N serialised messages, or an ``(N, size)`` uint8 array.

        Raises:
            BagError: Unknown channel, negative time or mismatched lengths.
        """
        self._check_channel(channel_id)
        times = np.asarray(log_time_ns)
        n = len(payloads)
        if times.shape != (n,) or (n and times.dtype.kind not in "iu"):
            msg = f"log_time_ns shape {times.shape} does not match {n} payloads"
            raise BagError(msg)
        if n == 0:
            return
        if times.min() < 0:
            msg = f"log_time_ns {times.min()} is negative; MCAP times are unsigned"
            raise BagError(msg)
        times = times.astype(np.uint64)
        matrix = as_matrix(payloads)
        seq = (self._sequence[channel_id] + np.arange(n, dtype=np.uint64)) & 0xFFFFFFFF
        self._sequence[channel_id] = int(seq[-1] + 1) & 0xFFFFFFFF
        if matrix is not None:
            size = matrix.shape[1]
            rec = np.empty(n, _message_dtype(size))
            rec["op"] = Opcode.MESSAGE
            rec["length"] = 22 + size
            rec["channel_id"] = channel_id
            rec["sequence"] = seq
            rec["log_time"] = times
            rec["publish_time"] = times
            flat = rec.view(np.uint8).reshape(n, MESSAGE_HEAD + size)
            flat[:, MESSAGE_HEAD:] = matrix
            blob = flat.reshape(-1).data
            offsets = np.arange(n + 1, dtype=np.uint64) * np.uint64(MESSAGE_HEAD + size)
        else:
            parts: list[BytesLike] = []
            pack = struct.Struct("<BQHIQQ").pack
            for data, t, s in zip(payloads, times.tolist(), seq.tolist(), strict=True):
                parts += (pack(Opcode.MESSAGE, 22 + len(data), channel_id, s, t, t), data)
            blob = memoryview(b"".join(parts))
            sizes = np.fromiter((len(p) for p in payloads), np.uint64, n) + MESSAGE_HEAD
            offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.uint64)
        self._count(channel_id, n, int(times.min()), int(times.max()))
        self._add_bulk(channel_id, times, offsets, blob)

    def flush(self) -> None:
        """Close the pending chunk, write it with its message indexes, flush the file."""
        pend = self._pending
        if not pend.count:
            return
        self._pending = _Pending()
        data = b"".join(pend.parts)
        index: dict[int, npt.NDArray[np.uint64]] = {}
        for cid, batches in pend.bulk.items():
            index[cid] = np.concatenate([np.column_stack(b) for b in batches])
        if pend.single:
            single = np.array(pend.single, dtype=np.uint64)
            for cid in np.unique(single[:, 0]).tolist():
                rows = single[single[:, 0] == cid, 1:]
                index[cid] = np.concatenate([index[cid], rows]) if cid in index else rows
        chunk_start = self._pos
        self._write(
            _CHUNK_HEAD.pack(
                Opcode.CHUNK,
                40 + len(data),
                pend.start_ns,
                pend.end_ns,
                len(data),
                zlib.crc32(data),
                0,
            )
            + struct.pack("<Q", len(data))
        )
        self._write(data)
        chunk_end = self._pos
        offsets: dict[int, int] = {}
        for cid in sorted(index):
            entries = index[cid]
            if np.any(np.diff(entries[:, 0].astype(np.int64)) < 0):
                entries = entries[np.argsort(entries[:, 0], kind="stable")]
            offsets[cid] = self._pos
            body = np.ascontiguousarray(entries, dtype="<u8").tobytes()
            self._write(INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body)
        self._file.flush()
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=pend.start_ns,
                message_end_time=pend.end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_end - chunk_start,
                message_index_offsets=offsets,
                message_index_length=self._pos - chunk_end,
                compression="",
                compressed_size=len(data),
                uncompressed_size=len(data),
            )
        )
        self.flushed_message_count += pend.count

    def add_chunk(
        self,
        *,
        start_ns: int,
        end_ns: int,
        compression: str,
        stored: bytes | memoryview,
        uncompressed_size: int,
        uncompressed_crc: int,
        index: Mapping[int, npt.NDArray[np.uint64]],
    ) -> None:
        """Write an already built chunk as it is (repair copies intact chunks byte for byte).

        Args:
            start_ns, end_ns: Log time range of its messages.
            compression: ``""``, ``zstd`` or ``lz4``.
            stored: The chunk's records as stored (compressed or not).
            uncompressed_size, uncompressed_crc: Of the records uncompressed (CRC 0: none).
            index: Per registered channel, ``(N, 2)`` of (log time, offset in the records).
        """
        self._check_open()
        for cid in index:
            self._check_channel(cid)
        self.flush()
        comp = compression.encode()
        head = struct.pack(
            "<BQQQQII",
            Opcode.CHUNK,
            8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(stored),
            start_ns,
            end_ns,
            uncompressed_size,
            uncompressed_crc,
            len(comp),
        )
        chunk_start = self._pos
        self._write(head + comp + struct.pack("<Q", len(stored)))
        self._write(stored)
        chunk_end = self._pos
        offsets: dict[int, int] = {}
        count = 0
        for cid in sorted(index):
            entries = np.asarray(index[cid], dtype=np.uint64).reshape(-1, 2)
            if entries.shape[0] == 0:
                continue
            if np.any(np.diff(entries[:, 0].astype(np.int64)) < 0):
                entries = entries[np.argsort(entries[:, 0], kind="stable")]
            offsets[cid] = self._pos
            body = np.ascontiguousarray(entries, dtype="<u8").tobytes()
            self._write(INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body)
            n = entries.shape[0]
            self._count(cid, n, int(entries[:, 0].min()), int(entries[:, 0].max()))
            count += n
        self._file.flush()
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start_ns,
                message_end_time=end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_end - chunk_start,
                message_index_offsets=offsets,
                message_index_length=self._pos - chunk_end,
                compression=compression,
                compressed_size=len(stored),
                uncompressed_size=uncompressed_size,
            )
        )
        self.flushed_message_count += count

    def finish(self) -> None:
        """Flush, write the summary and footer, close the file. Safe to call twice."""
        if self._finished:
            return
        self.flush()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        builder = RecordBuilder()
        groups: list[SummaryOffset] = []
        stats = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(self.channel_message_counts),
            chunk_count=len(self._chunk_indexes),
            message_count=self.message_count,
            message_end_time=self.message_end_ns if self.message_count else 0,
            message_start_time=self.message_start_ns if self.message_count else 0,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        for opcode, records in (
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [stats]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ):
            if not records:
                continue
            start = builder.count
            for record in records:
                record.write(builder)
            groups.append(SummaryOffset(opcode, summary_start + start, builder.count - start))
        offsets_start = summary_start + builder.count
        for group in groups:
            group.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start), crc)
        footer = RecordBuilder()
        Footer(
            summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc
        ).write(footer)
        self._write(summary + footer.end() + MAGIC)
        self._file.close()
        self._finished = True

    def abort(self) -> None:
        """Close without a summary, as a crash would (pending chunk lost)."""
        if not self._finished:
            self._file.close()
            self._finished = True

    # --- internals ------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._finished:
            msg = f"{self.path}: writer already finished"
            raise BagError(msg)

    def _check_channel(self, channel_id: int) -> None:
        self._check_open()
        if channel_id not in self._channels:
            msg = f"{self.path}: channel id {channel_id} not registered ({sorted(self._channels)})"
            raise BagError(msg)

    def _outside_window(self, log_time_ns: int) -> bool:
        """Whether this log time would stretch the pending chunk past its duration."""
        pend = self._pending
        if self._chunk_duration is None or not pend.count:
            return False
        span = max(pend.end_ns, log_time_ns) - min(pend.start_ns, log_time_ns)
        return span > self._chunk_duration

    def _count(self, channel_id: int, n: int, start_ns: int, end_ns: int) -> None:
        self.channel_message_counts[channel_id] += n
        self.message_start_ns = min(self.message_start_ns, start_ns)
        self.message_end_ns = max(self.message_end_ns, end_ns)

    def _add_bulk(
        self,
        channel_id: int,
        times: npt.NDArray[np.uint64],
        offsets: npt.NDArray[np.uint64],
        blob: memoryview,
    ) -> None:
        """Split a batch (record ``i`` at ``blob[offsets[i]:offsets[i+1]]``) into chunks."""
        n = times.shape[0]
        ordered = bool(n < 2 or np.all(times[1:] >= times[:-1]))
        i = 0
        while i < n:
            t_i = int(times[i])
            if self._outside_window(t_i):
                self.flush()
            pend = self._pending
            room = max(self._chunk_size - pend.nbytes, 1)
            # First record whose start lies at or beyond the room left in this chunk.
            j = int(np.searchsorted(offsets, offsets[i] + np.uint64(room), side="left"))
            j = min(max(j, i + 1), n)
            if self._chunk_duration is not None:
                # Records that keep the chunk within its time window (one at a time where
                # the batch is not in time order).
                start = min(pend.start_ns, t_i) if pend.count else t_i
                limit = np.uint64(min(start + self._chunk_duration, _U64_MAX))
                fit = int(np.searchsorted(times, limit, side="right")) if ordered else i + 1
                j = min(j, max(fit, i + 1))
            lo, hi = int(offsets[i]), int(offsets[j])
            part_times = times[i:j]
            pend.bulk[channel_id].append(
                (part_times, offsets[i:j] - np.uint64(lo) + np.uint64(pend.nbytes))
            )
            pend.parts.append(blob[lo:hi])
            pend.nbytes += hi - lo
            pend.count += j - i
            pend.start_ns = min(pend.start_ns, int(part_times.min()))
            pend.end_ns = max(pend.end_ns, int(part_times.max()))
            if pend.nbytes >= self._chunk_size:
                self.flush()
            i = j

    def _write_record(self, record: Any) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._write(builder.end())
        self._file.flush()

    def _write(self, data: BytesLike) -> None:
        self._file.write(data)
        self._pos += len(data)
