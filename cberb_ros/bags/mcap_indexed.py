"""Bulk reading of a complete MCAP file through its summary and chunk indexes.

:func:`read_summary` reads the summary section (channels, statistics, chunk indexes,
metadata); :func:`read_indexed` then reads each wanted chunk once, decompresses it and
uses its Message Index records to slice the payloads out without parsing record by record.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import ChunkIndex

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import (
    INDEX_HEAD,
    MESSAGE_HEAD,
    ChannelMessages,
    McapChannel,
    channels_from,
    order_by_time,
)


@dataclass
class McapSummary:
    """Summary section of a complete file."""

    channels: dict[int, McapChannel]
    channel_message_counts: dict[int, int]
    message_start_ns: int
    message_end_ns: int
    chunk_indexes: list[ChunkIndex]
    indexed: bool
    metadata: dict[str, dict[str, str]]


def read_summary(path: Path) -> McapSummary | None:
    """Summary of a complete file, or None when it has none usable for bulk reading.

    Raises:
        BagError: The summary is corrupt.
    """
    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception as exc:  # the mcap reader raises assorted errors on bad input
        msg = f"{path}: corrupt MCAP summary: {type(exc).__name__}: {exc}"
        raise BagError(msg) from None
    stats = summary.statistics
    indexed = bool(summary.chunk_indexes) or stats.message_count == 0
    return McapSummary(
        channels=channels_from(summary.schemas, summary.channels),
        channel_message_counts=dict(stats.channel_message_counts),
        message_start_ns=stats.message_start_time,
        message_end_ns=stats.message_end_time,
        chunk_indexes=sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset),
        indexed=indexed,
        metadata=metadata,
    )


def _decompress(path: Path, compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    try:
        if compression == "zstd":
            import zstandard

            return bytes(zstandard.decompress(data, max_output_size=size))
        if compression == "lz4":
            import lz4.frame  # type: ignore[import-untyped]

            return bytes(lz4.frame.decompress(data))
    except ImportError:
        pass
    except Exception as exc:  # the codecs raise their own error types
        msg = f"{path}: cannot decompress {compression} chunk: {exc}"
        raise BagError(msg) from None
    msg = f"{path}: unsupported chunk compression {compression!r} (supported: '', zstd, lz4)"
    raise BagError(msg)


_BYTES_1_9 = np.arange(1, 9)
_BYTES_9_11 = np.arange(9, 11)
_BYTES_15_23 = np.arange(15, 23)


def read_indexed(
    path: Path, summary: McapSummary, channel_ids: Collection[int]
) -> dict[int, ChannelMessages]:
    """Bulk-read the given channels of a complete, chunk-indexed file.

    Raises:
        BagError: A chunk or message index is inconsistent with the records.
    """
    wanted = set(channel_ids)
    times: dict[int, list[npt.NDArray[np.int64]]] = {c: [] for c in wanted}
    payloads: dict[int, list[bytes]] = {c: [] for c in wanted}
    with path.open("rb") as f:
        for ci in summary.chunk_indexes:
            cids = wanted.intersection(ci.message_index_offsets)
            if not cids:
                continue
            f.seek(ci.chunk_start_offset)
            buf = f.read(ci.chunk_length + ci.message_index_length)
            data = _chunk_records(path, ci, buf)
            u8 = np.frombuffer(data, np.uint8)
            for cid in cids:
                rel = ci.message_index_offsets[cid] - ci.chunk_start_offset
                op, _, index_cid, nbytes = INDEX_HEAD.unpack_from(buf, rel)
                if op != Opcode.MESSAGE_INDEX or index_cid != cid or nbytes % 16:
                    msg = f"{path}: bad message index at byte {ci.message_index_offsets[cid]}"
                    raise BagError(msg)
                pairs = np.frombuffer(buf, "<u8", nbytes // 8, rel + INDEX_HEAD.size)
                offs = pairs[1::2].astype(np.int64)
                t, chunk_payloads = _slice_messages(path, data, u8, offs, cid)
                times[cid].append(t)
                payloads[cid].extend(chunk_payloads)
    return {
        cid: order_by_time(
            np.concatenate(times[cid]) if times[cid] else np.zeros(0, np.int64), payloads[cid]
        )
        for cid in wanted
    }


def _chunk_records(path: Path, ci: ChunkIndex, buf: bytes) -> bytes:
    if len(buf) < 41 or buf[0] != Opcode.CHUNK:
        msg = f"{path}: no chunk record at byte {ci.chunk_start_offset}"
        raise BagError(msg)
    usize, crc, clen = struct.unpack_from("<QII", buf, 25)
    start = 41 + clen
    compression = buf[41:start].decode()
    (size,) = struct.unpack_from("<Q", buf, start)
    raw = buf[start + 8 : start + 8 + size]
    data = _decompress(path, compression, raw, usize)
    if len(raw) != size or len(data) != usize or (crc and zlib.crc32(data) != crc):
        msg = f"{path}: chunk at byte {ci.chunk_start_offset} is corrupt (size or CRC mismatch)"
        raise BagError(msg)
    return data


def _slice_messages(
    path: Path, data: bytes, u8: npt.NDArray[np.uint8], offs: npt.NDArray[np.int64], cid: int
) -> tuple[npt.NDArray[np.int64], list[bytes]]:
    """Log times and payloads of the Message records at ``offs`` inside chunk ``data``."""
    if offs.size == 0:
        return np.zeros(0, np.int64), []
    if offs.min() < 0 or offs.max() + MESSAGE_HEAD > len(data):
        msg = f"{path}: message index points outside its chunk"
        raise BagError(msg)
    lengths = u8[offs[:, None] + _BYTES_1_9].view("<u8")[:, 0].astype(np.int64)
    channel = u8[offs[:, None] + _BYTES_9_11].view("<u2")[:, 0]
    ends = offs + 9 + lengths
    if (
        np.any(u8[offs] != Opcode.MESSAGE)
        or np.any(channel != cid)
        or np.any(lengths < 22)
        or ends.max() > len(data)
    ):
        msg = f"{path}: message index of channel {cid} does not match the chunk's records"
        raise BagError(msg)
    log = u8[offs[:, None] + _BYTES_15_23].view("<u8")[:, 0].astype(np.int64)
    starts = (offs + MESSAGE_HEAD).tolist()
    return log, [data[s:e] for s, e in zip(starts, ends.tolist(), strict=True)]
