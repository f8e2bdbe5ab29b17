"""What the MCAP writer and both readers share: record layout constants and read results.

A Message record is a fixed head (opcode, length, channel id, sequence, log time, publish
time) followed by the payload; a Message Index record is a fixed head followed by
(log time, offset in chunk) pairs. Both readers return the channels of a file as
:class:`McapChannel` and each channel's messages, ordered by log time, as
:class:`ChannelMessages`.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from mcap.records import Channel, Schema

MAGIC = b"\x89MCAP0\r\n"
FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, crc
MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log, publish
INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel, byte length of the pairs


@dataclass(frozen=True)
class McapChannel:
    """A channel with its schema, as found in one file."""

    id: int
    topic: str
    message_encoding: str
    metadata: Mapping[str, str]
    schema_name: str
    schema_encoding: str
    schema_data: bytes


@dataclass(frozen=True)
class ChannelMessages:
    """Messages of one channel, ordered by log time."""

    log_time_ns: npt.NDArray[np.int64]
    payloads: list[bytes]


@dataclass
class Damage:
    """A byte range of a file that did not check, and what was lost with it.

    ``kind`` is ``chunk`` (a chunk whose records were dropped), ``records`` (a stretch the
    reader could not frame into records), ``index`` (a message index or summary record:
    rebuilt, nothing lost), ``summary`` (the summary section: rebuilt) or ``data`` (the
    data-section CRC fails although every chunk checks). ``lost_channels`` counts the lost
    messages per channel id where a message index tells (``{}``: none lost; None: unknown);
    ``messages_lost`` is the same per topic.
    """

    path: Path
    start: int
    end: int
    kind: str
    reason: str
    lost_channels: dict[int, int] | None = None
    messages_lost: dict[str, int] | None = None

    def __str__(self) -> str:
        """One line for logs and the CLI."""
        lost = (
            "messages lost: unknown"
            if self.messages_lost is None
            else f"messages lost: {sum(self.messages_lost.values())}"
        )
        where = f"{self.path}: bytes {self.start}-{self.end}"
        return f"{where} {self.kind} damaged ({self.reason}); {lost}"

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "file": str(self.path),
            "start": self.start,
            "end": self.end,
            "kind": self.kind,
            "reason": self.reason,
            "messages_lost": None if self.messages_lost is None else dict(self.messages_lost),
        }


def channels_from(
    schemas: Mapping[int, Schema], channels: Mapping[int, Channel]
) -> dict[int, McapChannel]:
    """Each channel of a file joined with its schema (empty fields when it has none)."""
    out = {}
    for cid, ch in channels.items():
        schema = schemas.get(ch.schema_id)
        out[cid] = McapChannel(
            id=cid,
            topic=ch.topic,
            message_encoding=ch.message_encoding,
            metadata=dict(ch.metadata),
            schema_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema_data=bytes(schema.data) if schema else b"",
        )
    return out


def order_by_time(log: npt.NDArray[np.int64], payloads: list[bytes]) -> ChannelMessages:
    """Stable sort by log time, skipped when already ordered (the usual case)."""
    if log.size > 1 and np.any(np.diff(log) < 0):
        order = np.argsort(log, kind="stable")
        return ChannelMessages(log[order], [payloads[i] for i in order.tolist()])
    return ChannelMessages(log, payloads)
