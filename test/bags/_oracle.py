"""An independent map of an MCAP file, for the damage tests: what each byte belongs to.

Written against the MCAP specification with ``struct`` and the ``mcap`` package's own chunk
parser (``breakup_chunk``), not with this package's reader: for every chunk its byte range,
the range its CRC protects and its messages; for every schema and channel each place a copy
of it lies (top level, inside a chunk, in the summary).
"""

from __future__ import annotations

import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class ChunkMap:
    start: int
    end: int
    data_start: int  # first byte of the stored (CRC-protected) records
    crc: int
    messages: list[tuple[int, int, bytes]]  # (channel id, log time, payload)


@dataclass
class FileMap:
    size: int
    chunks: list[ChunkMap] = field(default_factory=list)
    # Per schema / channel id: the byte ranges holding a copy ("chunk" copies by chunk index).
    schema_copies: dict[int, list[tuple[int, int]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    channel_copies: dict[int, list[tuple[int, int]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    channel_schema: dict[int, int] = field(default_factory=dict)
    channel_topic: dict[int, str] = field(default_factory=dict)
    summary: tuple[int, int] = (0, 0)  # summary section through the closing magic
    header_body: tuple[int, int] = (0, 0)  # the header record's strings (no CRC, no copy)
    metadata_bodies: list[tuple[int, int]] = field(default_factory=list)  # likewise
    # The id fields of top-level Schema and Channel records: changed, the record defines
    # another id that nothing uses (valid MCAP), while the summary keeps the original.
    definition_ids: list[tuple[int, int]] = field(default_factory=list)


def _chunk_messages(data: bytes, p: int, end: int) -> tuple[list, list, list, int, int] | None:
    """Messages, schemas and channels of the chunk record at ``data[p:end]`` (mcap's parser).

    None when it does not decompress or fails its CRC.
    """
    start_ns, end_ns, usize, crc, clen = struct.unpack_from("<QQQII", data, p + 9)
    comp = data[p + 41 : p + 41 + clen].decode("ascii", "replace")
    (nbytes,) = struct.unpack_from("<Q", data, p + 41 + clen)
    data_start = p + 41 + clen + 8
    if data_start + nbytes != end:
        return None
    chunk = Chunk(
        compression=comp,
        data=data[data_start:end],
        message_end_time=end_ns,
        message_start_time=start_ns,
        uncompressed_crc=crc,
        uncompressed_size=usize,
    )
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except Exception:  # any decompression or CRC error: the chunk does not check
        return None
    messages = [
        (r.channel_id, r.log_time, bytes(r.data)) for r in records if isinstance(r, Message)
    ]
    schemas = [r for r in records if isinstance(r, Schema)]
    channels = [r for r in records if isinstance(r, Channel)]
    return messages, schemas, channels, data_start, crc


def still_checks(damaged: bytes, c: ChunkMap) -> bool:
    """Whether a damaged copy of chunk ``c`` still decompresses and matches its CRC."""
    if c.end > len(damaged) or not c.crc:
        return False
    try:
        got = _chunk_messages(damaged, c.start, c.end)
    except (struct.error, ValueError):  # its header fields no longer fit the record
        return False
    return got is not None and got[0] == c.messages


def map_file(path: Path) -> FileMap:
    """Walk a complete, undamaged MCAP file."""
    data = path.read_bytes()
    assert data[:8] == MAGIC and data[-8:] == MAGIC
    out = FileMap(len(data))
    p = 8
    in_summary = False
    while p < len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, p)
        end = p + 9 + length
        if op == 0x01:
            out.header_body = (p + 9, end)
        elif op == 0x0C and not in_summary:
            out.metadata_bodies.append((p + 13, end))
        elif op == 0x0F:  # data end: the summary follows
            in_summary = True
            out.summary = (end, len(data))
        elif op == 0x03:
            (sid,) = struct.unpack_from("<H", data, p + 9)
            if not in_summary:
                out.schema_copies[sid].append((p, end))
                out.definition_ids.append((p + 9, p + 11))
        elif op == 0x04:
            cid, sid = struct.unpack_from("<HH", data, p + 9)
            out.channel_schema[cid] = sid
            if not in_summary:
                out.channel_copies[cid].append((p, end))
                out.definition_ids.append((p + 9, p + 11))
        elif op == 0x06:
            got = _chunk_messages(data, p, end)
            assert got is not None
            messages, schemas, channels, data_start, crc = got
            for schema in schemas:
                out.schema_copies[schema.id].append((p, end))
            for channel in channels:
                out.channel_copies[channel.id].append((p, end))
                out.channel_schema[channel.id] = channel.schema_id
                out.channel_topic[channel.id] = channel.topic
            out.chunks.append(ChunkMap(p, end, data_start, crc, messages))
        p = end
    # Topics from the summary's channel records (every writer here writes a summary).
    q = out.summary[0]
    while q < len(data) - 8 - 29:
        op, length = struct.unpack_from("<BQ", data, q)
        if op == 0x04:
            cid, _sid, tlen = struct.unpack_from("<HHI", data, q + 9)
            out.channel_topic[cid] = data[q + 17 : q + 17 + tlen].decode()
        q += 9 + length
    return out


def touched(changed: set[int], lo: int, hi: int) -> bool:
    """Whether any changed byte lies in ``[lo, hi)``."""
    return any(lo <= b < hi for b in changed)


@dataclass
class Expectation:
    """Messages a repair must keep, and the ones it may keep."""

    must: set[tuple[int, int, bytes]]
    may: set[tuple[int, int, bytes]]
    definitions_touched: bool
    detectable: bool  # some change can be found (a CRC, a copy, the framing or the length)


def expect(fmap: FileMap, changed: set[int], cut: int, damaged: bytes) -> Expectation:
    """What survives bytes ``changed`` and a cut of the file to ``cut`` bytes.

    A chunk whose changes leave its records decompressing to the same bytes (a flip in a
    zstd frame field that does not shape the output, say) still matches its CRC: its
    messages may be kept.
    """
    summary_ok = cut == fmap.size and not touched(changed, fmap.summary[0], fmap.size)

    def available(copies: list[tuple[int, int]], in_summary: bool) -> bool:
        if in_summary and summary_ok:
            return True
        return any(hi <= cut and not touched(changed, lo, hi) for lo, hi in copies)

    must: set[tuple[int, int, bytes]] = set()
    may: set[tuple[int, int, bytes]] = set()
    for c in fmap.chunks:
        if c.end > cut:
            continue
        intact = not touched(changed, c.start, c.end)
        # Only the header's time range lies outside the CRC's reach and the record framing.
        times_only = not touched(changed, c.start, c.start + 9) and not touched(
            changed, c.start + 25, c.end
        )
        framing_ok = not touched(changed, c.start, c.start + 9) and not touched(
            changed, c.start + 25, c.data_start
        )
        if not (intact or (times_only and c.crc) or (framing_ok and still_checks(damaged, c))):
            continue
        for m in c.messages:
            cid = m[0]
            defined = available(fmap.channel_copies[cid], True) and (
                fmap.channel_schema[cid] == 0
                or available(fmap.schema_copies[fmap.channel_schema[cid]], True)
            )
            may.add(m)
            if intact and defined:
                must.add(m)
    defs = [r for copies in fmap.channel_copies.values() for r in copies]
    defs += [r for copies in fmap.schema_copies.values() for r in copies]
    touched_defs = any(touched(changed, lo, hi) or hi > cut for lo, hi in defs)
    # Without a CRC or a copy to hold them against, the header's strings, the metadata
    # records' text and (when the summary is gone) the schemas and channels can change
    # unnoticed; so can a compressed chunk whose records decompress as they were.
    silent = [fmap.header_body, *fmap.metadata_bodies] + ([] if summary_ok else defs)
    silent += fmap.definition_ids
    # A change inside a compressed chunk that leaves its output (and so its CRC) as it was.
    silent += [(c.data_start, c.end) for c in fmap.chunks if still_checks(damaged, c)]
    hidden = all(any(lo <= b < hi for lo, hi in silent) for b in changed)
    detectable = cut < fmap.size or not hidden
    return Expectation(must, may, touched_defs or not summary_ok, detectable)
