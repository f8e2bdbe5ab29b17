"""MCAP files written byte by byte from the specification, over a matrix of its options.

The options are the ones the MCAP conformance suite varies, under its short names: chunks
(``ch``), message indexes (``mx``), chunk indexes (``chx``), statistics (``st``), schemas and
channels repeated in the summary (``rsh``, ``rch``), attachment and metadata indexes (``ax``,
``mdx``), summary offsets (``sum``) and bytes after every record's last field (``pad``, where
the specification lets a record grow). :func:`variants` yields every combination that makes
sense for an input, with the suite's rules; :func:`build` writes one file. Written with
``struct`` and ``zlib`` from the specification, independently of the package's writer and
reader, so the tests can hold the reader against the ``mcap`` library on the same bytes.

Besides the suite's inputs (:data:`SUITE_INPUTS`) the project adds its own
(:data:`EXTRA_INPUTS`): several topics, unknown and empty encodings, a schemaless channel,
out-of-order log times, and chunks of a few messages each, compressed or not.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

MAGIC = b"\x89MCAP0\r\n"
PAD = b"\x01\xff\xff"  # bytes after a record's fields, as a future version might add
FEATURES = ("ch", "mx", "st", "rsh", "rch", "ax", "mdx", "chx", "sum", "pad")

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 7, 8, 9, 10
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    schema_id: int
    message_encoding: str
    metadata: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class Message:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class Attachment:
    log_time: int
    create_time: int
    name: str
    media_type: str
    data: bytes


@dataclass(frozen=True)
class Metadata:
    name: str
    metadata: tuple[tuple[str, str], ...]


Record = Schema | Channel | Message | Attachment | Metadata


@dataclass(frozen=True)
class Input:
    """Records to write, and how the file around them is written."""

    name: str
    records: tuple[Record, ...]
    profile: str = ""
    library: str = ""
    compression: str = ""  # of every chunk: "", "zstd" or "lz4"
    chunk_messages: int = 0  # messages per chunk (0: one chunk for everything)


def _s(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def _map(pairs: Sequence[tuple[bytes, bytes]]) -> bytes:
    body = b"".join(k + v for k, v in pairs)
    return struct.pack("<I", len(body)) + body


def _str_map(pairs: Sequence[tuple[str, str]]) -> bytes:
    return _map([(_s(k), _s(v)) for k, v in pairs])


def _record(op: int, body: bytes, pad: bool = False) -> bytes:
    body += PAD if pad else b""
    return struct.pack("<BQ", op, len(body)) + body


def _schema(r: Schema, pad: bool) -> bytes:
    body = struct.pack("<H", r.id) + _s(r.name) + _s(r.encoding)
    return _record(OP_SCHEMA, body + struct.pack("<I", len(r.data)) + r.data, pad)


def _channel(r: Channel, pad: bool) -> bytes:
    body = struct.pack("<HH", r.id, r.schema_id) + _s(r.topic) + _s(r.message_encoding)
    return _record(OP_CHANNEL, body + _str_map(r.metadata), pad)


def _message(r: Message) -> bytes:
    head = struct.pack("<HIQQ", r.channel_id, r.sequence, r.log_time, r.publish_time)
    return _record(OP_MESSAGE, head + r.data)


def _compress(data: bytes, compression: str) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdCompressor().compress(data)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.compress(data))
    return data


@dataclass
class _Chunk:
    """Records of one chunk as they are added; message index entries per channel."""

    data: bytearray = field(default_factory=bytearray)
    index: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    times: list[int] = field(default_factory=list)

    def add(self, r: Record, indexed: bool) -> None:
        if isinstance(r, Schema):
            self.data += _schema(r, False)
        elif isinstance(r, Channel):
            if indexed:
                self.index.setdefault(r.id, [])
            self.data += _channel(r, False)
        elif isinstance(r, Message):
            if indexed:
                self.index.setdefault(r.channel_id, []).append((r.log_time, len(self.data)))
            self.times.append(r.log_time)
            self.data += _message(r)


def build(inp: Input, features: frozenset[str]) -> bytes:
    """The file of ``inp`` written with ``features``."""
    pad = "pad" in features
    out = bytearray(MAGIC)
    out += _record(OP_HEADER, _s(inp.profile) + _s(inp.library), pad)
    chunked = "ch" in features
    indexed = "mx" in features
    schemas = [r for r in inp.records if isinstance(r, Schema)]
    channels = [r for r in inp.records if isinstance(r, Channel)]
    messages = [r for r in inp.records if isinstance(r, Message)]
    counts: dict[int, int] = {}
    metadata_index: list[bytes] = []
    attachment_index: list[bytes] = []
    chunk_index: list[bytes] = []
    chunk = _Chunk()
    in_chunk = 0

    def close_chunk() -> None:
        nonlocal chunk, in_chunk
        raw = bytes(chunk.data)
        stored = _compress(raw, inp.compression)
        start, end = (min(chunk.times), max(chunk.times)) if chunk.times else (0, 0)
        at = len(out)
        body = struct.pack("<QQQI", start, end, len(raw), zlib.crc32(raw)) + _s(inp.compression)
        out.extend(_record(OP_CHUNK, body + struct.pack("<Q", len(stored)) + stored))
        chunk_length = len(out) - at
        offsets: list[tuple[int, int]] = []
        index_start = len(out)
        for cid, entries in chunk.index.items():
            offsets.append((cid, len(out)))
            pairs = b"".join(struct.pack("<QQ", t, o) for t, o in entries)
            out.extend(_record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(pairs)) + pairs, pad))
        if "chx" in features:
            body = struct.pack("<QQQQ", start, end, at, chunk_length)
            body += _map([(struct.pack("<H", c), struct.pack("<Q", o)) for c, o in offsets])
            body += struct.pack("<Q", len(out) - index_start) + _s(inp.compression)
            body += struct.pack("<QQ", len(stored), len(raw))
            chunk_index.append(_record(OP_CHUNK_INDEX, body, pad))
        chunk, in_chunk = _Chunk(), 0

    for r in inp.records:
        if isinstance(r, Message):
            counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
        if chunked and isinstance(r, Schema | Channel | Message):
            chunk.add(r, indexed)
            if isinstance(r, Message):
                in_chunk += 1
                if inp.chunk_messages and in_chunk == inp.chunk_messages:
                    close_chunk()
        elif isinstance(r, Schema):
            out += _schema(r, pad)
        elif isinstance(r, Channel):
            out += _channel(r, pad)
        elif isinstance(r, Message):
            out += _message(r)
        elif isinstance(r, Attachment):
            at = len(out)
            body = struct.pack("<QQ", r.log_time, r.create_time) + _s(r.name) + _s(r.media_type)
            body += struct.pack("<Q", len(r.data)) + r.data
            out += _record(OP_ATTACHMENT, body + struct.pack("<I", zlib.crc32(body)), pad)
            if "ax" in features:
                ix = struct.pack(
                    "<QQQQQ", at, len(out) - at, r.log_time, r.create_time, len(r.data)
                )
                attachment_index.append(
                    _record(OP_ATTACHMENT_INDEX, ix + _s(r.name) + _s(r.media_type), pad)
                )
        elif isinstance(r, Metadata):
            at = len(out)
            out += _record(OP_METADATA, _s(r.name) + _str_map(r.metadata), pad)
            if "mdx" in features:
                ix = struct.pack("<QQ", at, len(out) - at) + _s(r.name)
                metadata_index.append(_record(OP_METADATA_INDEX, ix, pad))
    if chunked and (chunk.data or not inp.chunk_messages):
        close_chunk()
    n_chunks = _count_chunks(out)
    out += _record(OP_DATA_END, struct.pack("<I", zlib.crc32(out)))
    summary_start = len(out)
    groups: list[tuple[int, int, int]] = []

    def group(op: int, records: Sequence[bytes]) -> None:
        at = len(out)
        for rec in records:
            out.extend(rec)
        if len(out) > at:
            groups.append((op, at, len(out) - at))

    group(OP_SCHEMA, [_schema(r, pad) for r in schemas] if "rsh" in features else [])
    group(OP_CHANNEL, [_channel(r, pad) for r in channels] if "rch" in features else [])
    if "st" in features:
        times = [m.log_time for m in messages]
        body = struct.pack(
            "<QHIIIIQQ",
            len(messages),
            len(schemas),
            len(channels),
            sum(isinstance(r, Attachment) for r in inp.records),
            sum(isinstance(r, Metadata) for r in inp.records),
            n_chunks,
            min(times, default=0),
            max(times, default=0),
        )
        body += _map([(struct.pack("<H", c), struct.pack("<Q", n)) for c, n in counts.items()])
        group(OP_STATISTICS, [_record(OP_STATISTICS, body, pad)])
    group(OP_METADATA_INDEX, metadata_index)
    group(OP_ATTACHMENT_INDEX, attachment_index)
    group(OP_CHUNK_INDEX, chunk_index)
    has_summary = len(out) > summary_start
    offsets_start = 0
    if "sum" in features:
        offsets_start = len(out)
        for op, at, length in groups:
            out += _record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, at, length), pad)
    head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start if has_summary else 0, offsets_start)
    crc = zlib.crc32(head, zlib.crc32(out[summary_start:]))
    out += head + struct.pack("<I", crc) + MAGIC
    return bytes(out)


def _count_chunks(data: bytearray) -> int:
    p, n = len(MAGIC), 0
    while p < len(data):
        op, length = struct.unpack_from("<BQ", data, p)
        n += op == OP_CHUNK
        p += 9 + length
    return n


def variants(inp: Input) -> Iterator[tuple[str, frozenset[str]]]:
    """Every feature set that makes sense for ``inp`` (the suite's rules), with its name."""
    kinds = {type(r) for r in inp.records}
    for mask in range(1 << len(FEATURES)):
        f = frozenset(FEATURES[i] for i in range(len(FEATURES)) if mask >> i & 1)
        if ("ax" in f and Attachment not in kinds) or ("mdx" in f and Metadata not in kinds):
            continue
        if ("rsh" in f and Schema not in kinds) or ("rch" in f and Channel not in kinds):
            continue
        if not kinds & {Message, Channel, Schema} and f & {"ch", "chx", "mx"}:
            continue
        if "sum" in f and not f & {"chx", "rsh", "rch", "mdx", "ax", "st"}:
            continue
        if f & {"chx", "mx"} and "ch" not in f:
            continue
        yield "-".join([inp.name, *sorted(f)]), f


_EXAMPLE = Schema(1, "Example", "c", bytes([4, 5, 6]))
_EXAMPLE_CHANNEL = Channel(1, "example", 1, "a", (("foo", "bar"),))
_TEN = tuple(
    Message(1, seq, t, t, bytes([1, 2, 3])) for seq, t in enumerate((0, 2, 1, 3, 3, 5, 4, 7, 8, 9))
)

SUITE_INPUTS = (
    Input("NoData", ()),
    Input(
        "OneSchemalessMessage",
        (Channel(1, "example", 0, "text"), Message(1, 10, 2, 1, bytes([1, 2, 3]))),
    ),
    Input("OneMessage", (_EXAMPLE, _EXAMPLE_CHANNEL, Message(1, 10, 2, 1, bytes([1, 2, 3])))),
    Input(
        "OneAttachment",
        (Attachment(2, 1, "myFile", "application/octet-stream", bytes([1, 2, 3])),),
    ),
    Input("OneMetadata", (Metadata("myMetadata", (("foo", "bar"),)),)),
    Input("TenMessages", (_EXAMPLE, _EXAMPLE_CHANNEL, *_TEN)),
)


def _mixed(ros2: bool = False) -> tuple[Record, ...]:
    """Four topics: a ros2 schema, an unknown one, an empty encoding, no schema at all.

    Under the ``ros2`` profile (``ros2``) the second schema is a ROS 2 one too, as the
    profile asks; its channel's message encoding stays one of rosbag2's other serializers.
    """
    other = Schema(2, "pkg/msg/Thing", "ros2idl", b"module pkg {};") if ros2 else None
    records: list[Record] = [
        Schema(1, "std_msgs/msg/String", "ros2msg", b"string data"),
        other or Schema(2, "Thing", "my_own_idl", b"\x00\xfe binary"),
        Channel(1, "/cdr", 1, "cdr", (("offered_qos_profiles", ""),)),
        Channel(2, "/custom", 2, "wrong_format"),
        Channel(3, "/empty", 0, ""),
        Channel(4, "/text", 0, "text"),
        Metadata("extra", (("k", "v"),)),
    ]
    # Out of order and with ties, interleaved across channels.
    times = (50, 10, 30, 30, 20, 70, 60, 40, 90, 80, 10, 100)
    for i, t in enumerate(times):
        cid = 1 + i % 4
        data = bytes([0, 1, 0, 0, 4, 0, 0, 0]) + b"abc\x00" if cid == 1 else bytes([i]) * (i + 1)
        records.append(Message(cid, 1000 + i, t, t + 5, data))
    records.insert(5, Channel(2, "/custom", 2, "wrong_format"))  # repeated, identical
    records.insert(1, Schema(1, "std_msgs/msg/String", "ros2msg", b"string data"))
    records.append(Attachment(5, 6, "notes.txt", "text/plain", b"hello"))
    return tuple(records)


EXTRA_INPUTS = (
    Input("Mixed", _mixed(), profile="", library="matrix"),
    Input("MixedRos2", _mixed(ros2=True), profile="ros2", library="matrix"),
    Input("MixedSmallChunks", _mixed(), profile="x-unknown", chunk_messages=3),
    Input("MixedZstd", _mixed(), compression="zstd", chunk_messages=5),
    Input("MixedLz4", _mixed(), compression="lz4", chunk_messages=4),
)


def expected_messages(inp: Input) -> list[tuple[str, int, int, int, bytes]]:
    """(topic, log time, publish time, sequence, data) of ``inp``, in log-time order."""
    topic = {r.id: r.topic for r in inp.records if isinstance(r, Channel)}
    out = [
        (topic[m.channel_id], m.log_time, m.publish_time, m.sequence, m.data)
        for m in inp.records
        if isinstance(m, Message)
    ]
    return sorted(out, key=lambda m: m[1])


__all__ = [
    "EXTRA_INPUTS",
    "FEATURES",
    "SUITE_INPUTS",
    "Input",
    "build",
    "expected_messages",
    "variants",
]
