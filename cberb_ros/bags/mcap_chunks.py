"""MCAP records checked before they are trusted: chunk headers, decompression, CRC, records.

A chunk is *intact* when its header agrees with its record length, its records decompress to
exactly the stated size, match the stated CRC32 (0 means the writer computed none) and tile
the uncompressed data exactly as Schema, Channel and Message records (opcodes 0x80 and up,
reserved for extensions, are skipped as the MCAP specification asks). The message index
written after a chunk is only a shortcut: :func:`chunk_records` uses it to locate the
messages in bulk when it agrees with the records, and walks the records one by one when it
does not. Every failure raises :class:`RecordError` with the reason; the callers turn it
into a damage report.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from cberb_ros.bags.mcap_records import MESSAGE_HEAD
from cberb_ros.bags.payloads import Payloads

IntArray = npt.NDArray[np.int64]

CHUNK_FIXED = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, len(compression)
RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
CHUNK_HEAD_BYTES = RECORD_HEAD.size + CHUNK_FIXED.size  # up to the compression string
COMPRESSIONS = ("", "zstd", "lz4")
# Schema encodings whose data the specification defines as UTF-8 text.
TEXT_SCHEMA_ENCODINGS = frozenset(("ros2msg", "ros2idl", "omgidl", "jsonschema", "ros1msg"))
# A chunk larger than this is taken for a damaged size field, not allocated.
MAX_CHUNK_BYTES = 1 << 31
_EXTENSION_OPCODES = 0x80


class RecordError(Exception):
    """A record that does not parse or does not check; the message says why."""


@dataclass(frozen=True)
class ChunkHeader:
    """The fields of a Chunk record before its compressed records (offsets in the file)."""

    offset: int
    record_bytes: int
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int
    data_bytes: int

    @property
    def end(self) -> int:
        """File offset just past the record."""
        return self.offset + self.record_bytes


def chunk_framed(buf: bytes | memoryview, at: int) -> bool:
    """Whether the Chunk record at ``buf[at:]`` has fields that add up to its length.

    Only the framing: the compression name and sizes may still be damaged.
    """
    if len(buf) - at < CHUNK_HEAD_BYTES:
        return False
    op, length = RECORD_HEAD.unpack_from(buf, at)
    clen = struct.unpack_from("<I", buf, at + CHUNK_HEAD_BYTES - 4)[0]
    p = at + CHUNK_HEAD_BYTES
    if op != Opcode.CHUNK or clen > 64 or len(buf) - p < clen + 8:
        return False
    (nbytes,) = struct.unpack_from("<Q", buf, p + clen)
    return CHUNK_FIXED.size + clen + 8 + nbytes == length


def parse_chunk_header(buf: bytes | memoryview, at: int, file_offset: int) -> ChunkHeader:
    """The header of the Chunk record at ``buf[at:]`` (``file_offset`` is its place in the file).

    Raises:
        RecordError: Not a chunk, a header cut short or inconsistent with the record length.
    """
    if len(buf) - at < CHUNK_HEAD_BYTES:
        raise RecordError("chunk header cut short")
    op, length = RECORD_HEAD.unpack_from(buf, at)
    if op != Opcode.CHUNK:
        raise RecordError(f"opcode 0x{op:02x} where a chunk should start")
    start, end, usize, crc, clen = CHUNK_FIXED.unpack_from(buf, at + RECORD_HEAD.size)
    p = at + CHUNK_HEAD_BYTES
    if clen > 64 or len(buf) - p < clen + 8:
        raise RecordError(f"chunk compression field of {clen} bytes")
    try:
        compression = bytes(buf[p : p + clen]).decode("ascii")
    except UnicodeDecodeError:
        raise RecordError("chunk compression name is not ASCII") from None
    (nbytes,) = struct.unpack_from("<Q", buf, p + clen)
    if CHUNK_FIXED.size + clen + 8 + nbytes != length:
        raise RecordError(
            f"chunk record length {length} disagrees with its fields "
            f"({CHUNK_FIXED.size + clen + 8} + {nbytes} bytes of records)"
        )
    if compression not in COMPRESSIONS:
        raise RecordError(f"unsupported chunk compression {compression!r}")
    if usize > MAX_CHUNK_BYTES or (compression == "" and usize != nbytes):
        raise RecordError(f"implausible uncompressed size {usize} ({nbytes} bytes stored)")
    data_at = p + clen + 8
    return ChunkHeader(
        offset=file_offset,
        record_bytes=RECORD_HEAD.size + length,
        start_ns=start,
        end_ns=end,
        uncompressed_size=usize,
        crc=crc,
        compression=compression,
        data_offset=file_offset + (data_at - at),
        data_bytes=nbytes,
    )


def decompress_chunk(header: ChunkHeader, stored: bytes | memoryview) -> bytes:
    """The uncompressed records of a chunk, checked against its size and CRC.

    Raises:
        RecordError: Decompression fails, the size or the CRC disagrees.
    """
    size = header.uncompressed_size
    if header.compression == "":
        data = bytes(stored)
    elif header.compression == "zstd":
        data = _zstd(stored, size)
    else:
        data = _lz4(stored, size)
    if len(data) != size:
        raise RecordError(f"chunk decompresses to {len(data)} bytes, its header says {size}")
    if header.crc and zlib.crc32(data) != header.crc:
        raise RecordError(
            f"chunk CRC mismatch (stored 0x{header.crc:08x}, computed 0x{zlib.crc32(data):08x})"
        )
    return data


def _zstd(stored: bytes | memoryview, size: int) -> bytes:
    import zstandard

    try:
        content = zstandard.frame_content_size(bytes(stored[:18]))
        dctx = zstandard.ZstdDecompressor()
        if content == size:
            return bytes(dctx.decompress(stored, max_output_size=size))
        # No (or another) content size in the frame: read at most one byte too many, so a
        # damaged header can neither allocate nor hide anything.
        with dctx.stream_reader(bytes(stored)) as reader:
            return bytes(reader.read(size + 1))
    except zstandard.ZstdError as exc:
        raise RecordError(f"zstd chunk does not decompress: {exc}") from None


def _lz4(stored: bytes | memoryview, size: int) -> bytes:
    import lz4.frame  # type: ignore[import-untyped]

    try:
        decoder = lz4.frame.LZ4FrameDecompressor()
        data = bytes(decoder.decompress(bytes(stored), max_length=size + 1))
    except RuntimeError as exc:  # lz4 reports every frame error as RuntimeError
        raise RecordError(f"lz4 chunk does not decompress: {exc}") from None
    if not decoder.eof and len(data) <= size:
        raise RecordError("lz4 chunk ends inside its frame")
    return data


# --- records ------------------------------------------------------------------------------


def _string(buf: bytes | memoryview, p: int, end: int) -> tuple[str, int]:
    if end - p < 4:
        raise RecordError("string length cut short")
    (n,) = struct.unpack_from("<I", buf, p)
    p += 4
    if n > end - p:
        raise RecordError(f"string of {n} bytes overruns its record")
    try:
        return bytes(buf[p : p + n]).decode("utf-8"), p + n
    except UnicodeDecodeError:
        raise RecordError("string is not UTF-8") from None


def parse_schema(buf: bytes | memoryview, p: int, end: int, *, exact: bool = False) -> Schema:
    """The Schema record whose fields lie in ``buf[p:end]`` (bytes after them ignored).

    Args:
        buf: The bytes holding the record.
        p: Where its fields start.
        end: Where the record ends.
        exact: Refuse bytes after the fields (a resynchronisation's stronger test).

    Raises:
        RecordError: A field overruns the record, schema id 0 (reserved), or schema data of
            a text encoding that is not UTF-8.
    """
    if end - p < 2:
        raise RecordError("schema record cut short")
    (sid,) = struct.unpack_from("<H", buf, p)
    name, q = _string(buf, p + 2, end)
    encoding, q = _string(buf, q, end)
    if end - q < 4:
        raise RecordError("schema data length cut short")
    (n,) = struct.unpack_from("<I", buf, q)
    if q + 4 + n > end or (exact and q + 4 + n != end):
        raise RecordError("schema fields do not fill the record")
    if sid == 0:
        raise RecordError("schema id 0 is reserved")
    data = bytes(buf[q + 4 : q + 4 + n])
    if encoding in TEXT_SCHEMA_ENCODINGS:
        try:
            data.decode("utf-8")
        except UnicodeDecodeError:
            raise RecordError(f"{encoding} schema {name!r} is not UTF-8 text") from None
    return Schema(id=sid, name=name, encoding=encoding, data=data)


def parse_channel(buf: bytes | memoryview, p: int, end: int, *, exact: bool = False) -> Channel:
    """The Channel record whose fields lie in ``buf[p:end]`` (bytes after them ignored).

    Raises:
        RecordError: A field overruns the record (or, when ``exact``, does not fill it).
    """
    if end - p < 4:
        raise RecordError("channel record cut short")
    cid, schema_id = struct.unpack_from("<HH", buf, p)
    topic, q = _string(buf, p + 4, end)
    encoding, q = _string(buf, q, end)
    metadata = parse_string_map(buf, q, end, exact=exact)
    return Channel(
        id=cid, topic=topic, message_encoding=encoding, metadata=metadata, schema_id=schema_id
    )


def parse_string_map(
    buf: bytes | memoryview, p: int, end: int, *, exact: bool = False
) -> dict[str, str]:
    """A map<string, string> at ``buf[p:]`` that ends at or before ``end``.

    Raises:
        RecordError: It overruns ``end`` (or, when ``exact``, does not end there).
    """
    if end - p < 4:
        raise RecordError("map length cut short")
    (n,) = struct.unpack_from("<I", buf, p)
    q, stop = p + 4, p + 4 + n
    if stop > end or (exact and stop != end):
        raise RecordError("map does not fill its record")
    out: dict[str, str] = {}
    while q < stop:
        key, q = _string(buf, q, stop)
        value, q = _string(buf, q, stop)
        out[key] = value
    return out


@dataclass
class ChannelSlice:
    """Messages of one channel inside one chunk, ordered by log time."""

    log_time_ns: IntArray
    record_offsets: IntArray
    payload_bytes: IntArray

    def __len__(self) -> int:
        """Number of messages."""
        return int(self.log_time_ns.size)


@dataclass
class ChunkRecords:
    """What an intact chunk holds."""

    data: bytes
    messages: dict[int, ChannelSlice] = field(default_factory=dict)
    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    index_agreed: bool = True

    @property
    def message_count(self) -> int:
        """Messages over all channels."""
        return sum(len(s) for s in self.messages.values())

    def time_range(self) -> tuple[int, int]:
        """Smallest and largest log time (0, 0 without messages)."""
        logs = [s.log_time_ns for s in self.messages.values() if len(s)]
        if not logs:
            return 0, 0
        return min(int(t[0]) for t in logs), max(int(t[-1]) for t in logs)

    def publish_times(self, cid: int) -> IntArray:
        """The channel's publish times, in the order of :attr:`messages`."""
        return self._field(cid, 23, "<u8").astype(np.int64)

    def sequences(self, cid: int) -> npt.NDArray[np.uint32]:
        """The channel's sequence numbers, in the order of :attr:`messages`."""
        return self._field(cid, 11, "<u4").astype(np.uint32)

    def _field(self, cid: int, at: int, dtype: str) -> npt.NDArray[np.generic]:
        offsets = self.messages[cid].record_offsets
        width = np.dtype(dtype).itemsize
        if offsets.size == 0:
            return np.zeros(0, dtype)
        u8 = np.frombuffer(self.data, np.uint8)
        return u8[offsets[:, None] + np.arange(at, at + width)].copy().view(dtype)[:, 0]

    def payloads(self, cid: int) -> Payloads:
        """The channel's payloads: one ``(N, size)`` uint8 array when they share a size."""
        s = self.messages[cid]
        starts = s.record_offsets + MESSAGE_HEAD
        return payload_rows(self.data, starts, s.payload_bytes)


def payload_rows(data: bytes, starts: IntArray, sizes: IntArray) -> Payloads:
    """Payloads at ``data[starts[i]: starts[i] + sizes[i]]``, in bulk when sizes agree."""
    n = int(starts.size)
    if n == 0:
        return np.zeros((0, 0), np.uint8)
    size = int(sizes[0])
    if np.all(sizes == size):
        u8 = np.frombuffer(data, np.uint8)
        if n > 1:
            stride = int(starts[1] - starts[0])
            first = int(starts[0])
            if (
                stride >= size
                and first + stride * (n - 1) + size <= len(data)
                and (np.diff(starts) == stride).all()
            ):
                # Equally spaced records (one channel written in a run): a strided view.
                view = np.ndarray(
                    (n, size), np.uint8, buffer=data, offset=first, strides=(stride, 1)
                )
                return np.array(view)
        return u8[starts[:, None] + np.arange(size)]
    return [data[s : s + z] for s, z in zip(starts.tolist(), sizes.tolist(), strict=True)]


_U8_1_9 = np.arange(1, 9)
_U8_9_11 = np.arange(9, 11)
_U8_15_23 = np.arange(15, 23)


def chunk_records(
    data: bytes, index: Mapping[int, npt.NDArray[np.uint64]] | None = None
) -> ChunkRecords:
    """Locate the records of an uncompressed chunk: by its message index when that agrees.

    Args:
        data: The chunk's uncompressed, CRC-checked records.
        index: Message index entries per channel, ``(N, 2)`` of (log time, offset), or None.

    Raises:
        RecordError: The data does not tile into whole Schema, Channel and Message records.
    """
    if index:
        fast = _by_index(data, index)
        if fast is not None:
            return fast
    out = _walk(data, agreed=True)
    if index is not None:
        out.index_agreed = _index_agrees(out, index)
    return out


def _index_agrees(records: ChunkRecords, index: Mapping[int, npt.NDArray[np.uint64]]) -> bool:
    """Whether the index lists exactly the walked messages (empty entries list none)."""
    listed = {cid for cid, e in index.items() if e.size}
    if listed != {cid for cid, s in records.messages.items() if len(s)}:
        return False
    for cid in listed:
        s, e = records.messages[cid], index[cid]
        walked = sorted(zip(s.log_time_ns.tolist(), s.record_offsets.tolist(), strict=True))
        if walked != sorted(map(tuple, e.astype(np.int64).tolist())):
            return False
    return True


_HEAD_DTYPE = np.dtype(
    {
        "names": ["op", "length", "channel", "log"],
        "formats": ["u1", "<u8", "<u2", "<u8"],
        "offsets": [0, 1, 9, 15],
        "itemsize": MESSAGE_HEAD,
    }
)


def _run_of_one_channel(
    data: bytes, cid: int, entries: npt.NDArray[np.uint64]
) -> ChunkRecords | None:
    """The common chunk: one channel's equal records back to back (None: not that).

    Read as a strided view of record heads: every head at k * stride must be a Message of
    that channel, ``stride`` long, with the index's log time; together they then tile the
    chunk exactly, whatever offsets the index gave (``index_agreed`` says whether it gave
    theirs).
    """
    n = int(entries.shape[0])
    if n < 2 or entries[0, 1] != 0:
        return None
    stride = int(entries[1, 1])
    if stride < MESSAGE_HEAD or stride * n != len(data):
        return None
    heads = np.ndarray((n,), _HEAD_DTYPE, buffer=data, offset=0, strides=(stride,))
    logs = entries[:, 0]
    bad = (
        (heads["op"] != Opcode.MESSAGE)
        | (heads["length"] != stride - 9)
        | (heads["channel"] != cid)
        | (heads["log"] != logs)
    )
    if bad.any():
        return None
    log = logs.astype(np.int64)
    o = np.arange(0, stride * n, stride, dtype=np.int64)
    # The records are read where they tile the chunk; an index that put them elsewhere is
    # itself damaged (a reader that seeks by it would miss them) and is rebuilt.
    agreed = bool(np.array_equal(entries[:, 1].astype(np.int64), o))
    if (log[1:] < log[:-1]).any():
        k = np.argsort(log, kind="stable")
        log, o = log[k], o[k]
    out = ChunkRecords(data, index_agreed=agreed)
    out.messages[cid] = ChannelSlice(log, o, np.full(n, stride - MESSAGE_HEAD, np.int64))
    return out


def _by_index(data: bytes, index: Mapping[int, npt.NDArray[np.uint64]]) -> ChunkRecords | None:
    """Records located through the index, or None when the index disagrees with them."""
    parts = [(cid, e) for cid, e in index.items() if e.size]
    if not parts:
        return None
    if len(parts) == 1:
        quick = _run_of_one_channel(data, *parts[0])
        if quick is not None:
            return quick
    offs = np.concatenate([e[:, 1] for _, e in parts]).astype(np.int64)
    logs = np.concatenate([e[:, 0] for _, e in parts]).astype(np.int64)
    cids = np.concatenate([np.full(e.shape[0], c, np.int64) for c, e in parts])
    n = len(data)
    if offs.min() < 0 or offs.max() + MESSAGE_HEAD > n:
        return None
    u8 = np.frombuffer(data, np.uint8)
    lengths = u8[offs[:, None] + _U8_1_9].view("<u8")[:, 0].astype(np.int64)
    ends = offs + 9 + lengths
    if (
        np.any(u8[offs] != Opcode.MESSAGE)
        or np.any(lengths < MESSAGE_HEAD - 9)
        or ends.max() > n
        or np.any(u8[offs[:, None] + _U8_9_11].view("<u2")[:, 0] != cids)
        or np.any(u8[offs[:, None] + _U8_15_23].view("<u8")[:, 0].astype(np.int64) != logs)
    ):
        return None
    order = np.argsort(offs, kind="stable")
    so, se = offs[order], ends[order]
    if np.any(so[1:] < se[:-1]):
        return None  # overlapping records: the index is wrong
    out = ChunkRecords(data)
    # Gaps between messages hold the other records (schemas, channels) or nothing.
    gap_from = np.concatenate([[0], se])
    gap_to = np.concatenate([so, [n]])
    for a, b in zip(
        gap_from[gap_from != gap_to].tolist(), gap_to[gap_from != gap_to].tolist(), strict=True
    ):
        if b < a:
            return None
        try:
            gap = _walk(data, start=a, stop=b, agreed=True)
        except RecordError:
            return None
        if gap.messages:
            return None  # a message the index does not list
        out.schemas += gap.schemas
        out.channels += gap.channels
    for cid, _ in parts:
        sel = cids == cid
        log, o, ln = logs[sel], offs[sel], lengths[sel]
        if log.size > 1 and np.any(np.diff(log) < 0):
            k = np.argsort(log, kind="stable")
            log, o, ln = log[k], o[k], ln[k]
        out.messages[cid] = ChannelSlice(log, o, ln - (MESSAGE_HEAD - 9))
    return out


_MSG_FIELDS = struct.Struct("<HIQ")  # channel, sequence, log time


def _walk(data: bytes, *, start: int = 0, stop: int | None = None, agreed: bool) -> ChunkRecords:
    """Walk records one by one (the fallback, and the gaps between indexed messages)."""
    end_all = len(data) if stop is None else stop
    p = start
    cids: list[int] = []
    logs: list[int] = []
    offs: list[int] = []
    sizes: list[int] = []
    out = ChunkRecords(data, index_agreed=agreed)
    unpack_head = RECORD_HEAD.unpack_from
    unpack_msg = _MSG_FIELDS.unpack_from
    while p < end_all:
        if end_all - p < RECORD_HEAD.size:
            raise RecordError(f"record head cut short at byte {p} of the chunk")
        op, length = unpack_head(data, p)
        end = p + RECORD_HEAD.size + length
        if end > end_all:
            raise RecordError(f"record at byte {p} of the chunk overruns it ({length} bytes)")
        if op == Opcode.MESSAGE:
            if length < MESSAGE_HEAD - 9:
                raise RecordError(f"message record of {length} bytes at byte {p} of the chunk")
            cid, _seq, log = unpack_msg(data, p + 9)
            cids.append(cid)
            logs.append(log)
            offs.append(p)
            sizes.append(length - (MESSAGE_HEAD - 9))
        elif op == Opcode.SCHEMA:
            out.schemas.append(parse_schema(data, p + 9, end))
        elif op == Opcode.CHANNEL:
            out.channels.append(parse_channel(data, p + 9, end))
        elif op < _EXTENSION_OPCODES:
            raise RecordError(f"record opcode 0x{op:02x} inside a chunk (byte {p})")
        p = end
    if cids:
        c = np.array(cids, np.int64)
        lg = np.array(logs, np.uint64).astype(np.int64)
        of = np.array(offs, np.int64)
        sz = np.array(sizes, np.int64)
        for cid in np.unique(c).tolist():
            sel = c == cid
            log, o, s = lg[sel], of[sel], sz[sel]
            if log.size > 1 and np.any(np.diff(log) < 0):
                k = np.argsort(log, kind="stable")
                log, o, s = log[k], o[k], s[k]
            out.messages[int(cid)] = ChannelSlice(log, o, s)
    return out


def parse_message_indexes(
    buf: bytes | memoryview, at: int, nbytes: int, *, exact: bool = False
) -> dict[int, npt.NDArray[np.uint64]]:
    """The Message Index records in ``buf[at: at + nbytes]``, per channel ``(N, 2)``.

    Bytes after a record's entries are ignored (``exact`` refuses them).

    Raises:
        RecordError: A record that is not a well-formed Message Index.
    """
    out: dict[int, npt.NDArray[np.uint64]] = {}
    p, stop = at, at + nbytes
    while p < stop:
        if stop - p < 15:
            raise RecordError("message index record cut short")
        op, length = RECORD_HEAD.unpack_from(buf, p)
        cid, pairs = struct.unpack_from("<HI", buf, p + 9)
        fits = length == 6 + pairs if exact else length >= 6 + pairs
        if op != Opcode.MESSAGE_INDEX or not fits or pairs % 16 or p + 9 + length > stop:
            raise RecordError(f"malformed message index record at byte {p}")
        out[cid] = np.frombuffer(buf, "<u8", pairs // 8, p + 15).reshape(-1, 2).astype(np.uint64)
        p += 9 + length
    return out


__all__ = [
    "CHUNK_HEAD_BYTES",
    "COMPRESSIONS",
    "ChannelSlice",
    "ChunkHeader",
    "ChunkRecords",
    "RecordError",
    "chunk_framed",
    "chunk_records",
    "decompress_chunk",
    "parse_channel",
    "parse_chunk_header",
    "parse_message_indexes",
    "parse_schema",
    "parse_string_map",
    "payload_rows",
]
