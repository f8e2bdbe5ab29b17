"""Tolerant reading of a possibly truncated MCAP file, record by record.

:func:`probe_mcap` tells a complete file from a truncated one by its footer and closing
magic. :class:`McapScan` walks the records with ``mcap.stream_reader.StreamReader`` and
stops cleanly at the first incomplete or broken record, which is how truncated files are
recovered; :func:`scan_messages` groups what it finds by channel.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import (
    FOOTER_BYTES,
    MAGIC,
    ChannelMessages,
    McapChannel,
    channels_from,
    order_by_time,
)


def probe_mcap(path: Path) -> bool:
    """True if ``path`` is a complete MCAP file, False if it is a truncated one.

    A file that is empty or shorter than the magic but agrees with it counts as truncated.

    Raises:
        BagError: The file cannot be read or does not start with the MCAP magic.
    """
    try:
        with path.open("rb") as f:
            head = f.read(len(MAGIC))
            size = f.seek(0, 2)
            if head != MAGIC[: len(head)]:
                msg = f"{path}: not an MCAP file (starts with {head!r}, expected {MAGIC!r})"
                raise BagError(msg)
            if size < 2 * len(MAGIC) + FOOTER_BYTES:
                return False
            f.seek(size - len(MAGIC) - FOOTER_BYTES)
            tail = f.read()
    except OSError as exc:
        msg = f"{path}: cannot read: {exc.strerror or exc}"
        raise BagError(msg) from None
    return tail[-len(MAGIC) :] == MAGIC and tail[:9] == struct.pack("<BQ", Opcode.FOOTER, 20)


class McapScan:
    """Walk the records of a possibly truncated file; stop at the first broken record.

    Iterating yields Schema, Channel, Message and Metadata records in file order (chunk
    contents only once the whole chunk is intact). Afterwards ``complete`` tells whether
    the footer was reached, ``valid_bytes`` where the last intact record ends and
    ``error`` why the walk stopped early.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.complete = False
        self.valid_bytes = 0
        self.file_size = 0
        self.error = ""

    def __iter__(self) -> Iterator[Schema | Channel | Message | Metadata]:
        """Records in file order."""
        try:
            with self.path.open("rb") as f:
                self.file_size = f.seek(0, 2)
                f.seek(0)
                head = f.read(len(MAGIC))
                if head != MAGIC[: len(head)]:
                    msg = f"{self.path}: not an MCAP file (starts with {head!r})"
                    raise BagError(msg)
                if len(head) < len(MAGIC):
                    self.error = f"file ends inside the magic ({self.file_size} bytes)"
                    return
                f.seek(0)
                yield from self._walk(f)
        except OSError as exc:
            msg = f"{self.path}: cannot read: {exc.strerror or exc}"
            raise BagError(msg) from None

    def _walk(self, f: BinaryIO) -> Iterator[Schema | Channel | Message | Metadata]:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=max(self.file_size, 1))
        records = reader.records
        in_summary = False
        while True:
            try:
                record = next(records)
                inner = (
                    breakup_chunk(record, validate_crc=True)
                    if isinstance(record, Chunk)
                    else [record]
                )
            except StopIteration:
                return
            except Exception as exc:  # EndOfFile, struct.error, CRC and codec errors alike
                detail = f"{type(exc).__name__}: {exc}".rstrip(": ")
                self.error = f"incomplete or broken record at byte {self.valid_bytes} ({detail})"
                return
            self.valid_bytes = f.tell()
            if isinstance(record, DataEnd):
                in_summary = True  # schemas/channels after this point are repeats
            elif isinstance(record, Footer):
                self.complete = True
            for item in inner:
                if isinstance(item, Message | Metadata) or (
                    not in_summary and isinstance(item, Schema | Channel)
                ):
                    yield item


def scan_messages(
    path: Path, topics: Collection[str] | None = None
) -> tuple[McapScan, dict[int, McapChannel], dict[int, ChannelMessages], dict[str, dict[str, str]]]:
    """Everything intact in a (possibly truncated) file, grouped by channel.

    Returns:
        The finished scan, channels, messages of the wanted topics, metadata records.
    """
    scan = McapScan(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    times: dict[int, list[int]] = defaultdict(list)
    payloads: dict[int, list[bytes]] = defaultdict(list)
    metadata: dict[str, dict[str, str]] = {}
    keep: dict[int, bool] = {}
    for record in scan:
        if isinstance(record, Message):
            cid = record.channel_id
            if keep.get(cid, False):
                times[cid].append(record.log_time)
                payloads[cid].append(record.data)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
            keep[record.id] = topics is None or record.topic in topics
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
    messages = {
        cid: order_by_time(np.array(times[cid], dtype=np.int64), payloads[cid])
        for cid, wanted in keep.items()
        if wanted
    }
    return scan, channels_from(schemas, channels), messages, metadata
