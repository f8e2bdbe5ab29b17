"""rosbag2's sqlite3 storage read straight from its tables, every message the files hold.

A rosbag2 ``.db3`` file keeps its topics in a ``topics`` table (id, name, type,
serialization format, offered QoS as YAML text and, from Iron on, the type description
hash) and its messages in a ``messages`` table (topic id, timestamp, data). Reading them
directly, rather than through a reader that first matches the files' topics to
metadata.yaml's (by their QoS text, literally), delivers every message whatever
metadata.yaml says, and the counts reported are the rows those queries deliver. The files
of a split bag are read in metadata.yaml's order as one bag.
"""

from __future__ import annotations

import dataclasses
import sqlite3
from collections.abc import Collection, Iterator, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

from cberb_ros.bags.errors import BagError

# Messages per query step: flat memory on long bags.
SQLITE_BATCH = 65_536


@dataclass(frozen=True)
class SqliteTopic:
    """One topic over the files of a sqlite3 bag."""

    name: str
    msgtype: str
    serialization_format: str
    offered_qos_profiles: str
    type_description_hash: str
    message_count: int


def connect(path: Path) -> sqlite3.Connection:
    """A read-only connection (``immutable`` where the directory is not writable).

    Raises:
        BagError: The file cannot be opened as a database.
    """
    last: Exception | None = None
    for flags in ("mode=ro", "immutable=1"):
        try:
            conn = sqlite3.connect(f"{path.resolve().as_uri()}?{flags}", uri=True)
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.Error as exc:
            last = exc
            continue
        # Text that is not UTF-8 (a damaged row) reads with replacement characters.
        conn.text_factory = lambda raw: raw.decode("utf-8", "replace")
        return conn
    msg = f"{path}: not a readable sqlite3 database: {last}"
    raise BagError(msg)


def _text(value: object) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return "" if value is None else str(value)


def read_topics(conn: sqlite3.Connection, path: Path) -> dict[int, SqliteTopic]:
    """The topics of one file by their row id, with their message counts.

    Raises:
        BagError: No ``topics`` or ``messages`` table, or the tables do not read.
    """
    try:
        columns = {_text(r[1]) for r in conn.execute("PRAGMA table_info(topics)")}
        if not {"id", "name", "type"} <= columns:
            msg = f"{path}: no rosbag2 topics table (columns: {sorted(columns) or 'none'})"
            raise BagError(msg)
        wanted = ["serialization_format", "offered_qos_profiles", "type_description_hash"]
        extra = [c if c in columns else "''" for c in wanted]
        rows = conn.execute(f"SELECT id, name, type, {', '.join(extra)} FROM topics").fetchall()
        counts = dict(
            conn.execute("SELECT topic_id, count(*) FROM messages GROUP BY topic_id").fetchall()
        )
    except sqlite3.Error as exc:
        msg = f"{path}: the sqlite3 tables do not read: {exc}"
        raise BagError(msg) from None
    return {
        int(r[0]): SqliteTopic(
            _text(r[1]),
            _text(r[2]),
            _text(r[3]) or "cdr",
            _text(r[4]),
            _text(r[5]),
            int(counts.get(r[0], 0)),
        )
        for r in rows
    }


class SqliteBag:
    """The sqlite3 files of one bag, read as one.

    Raises:
        BagError: A file that is not a readable rosbag2 sqlite3 database.
    """

    def __init__(self, files: Sequence[Path]) -> None:
        self.files = tuple(files)
        self._by_file: list[dict[int, SqliteTopic]] = []
        for f in self.files:
            with closing(connect(f)) as conn:
                self._by_file.append(read_topics(conn, f))
        self.topics: dict[str, SqliteTopic] = {}
        for table in self._by_file:
            for t in table.values():
                seen = self.topics.get(t.name)
                if seen is None:
                    self.topics[t.name] = t
                else:
                    n = seen.message_count + t.message_count
                    self.topics[t.name] = dataclasses.replace(seen, message_count=n)

    def iter_rows(self, names: Collection[str]) -> Iterator[tuple[str, list[int], list[bytes]]]:
        """(topic, timestamps, payloads) runs of the wanted topics, file by file in time order.

        Raises:
            BagError: A file stops reading part way, or delivers other counts than it holds.
        """
        wanted = set(names)
        for path, table in zip(self.files, self._by_file, strict=True):
            ids = {tid: t.name for tid, t in table.items() if t.name in wanted}
            if not ids:
                continue
            delivered = dict.fromkeys(ids, 0)
            marks = ",".join("?" * len(ids))
            query = (
                f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) "
                "ORDER BY timestamp, id"
            )
            try:
                with closing(connect(path)) as conn:
                    cur = conn.execute(query, list(ids))
                    while rows := cur.fetchmany(SQLITE_BATCH):
                        runs: dict[int, tuple[list[int], list[bytes]]] = {}
                        for tid, stamp, data in rows:
                            times, datas = runs.setdefault(tid, ([], []))
                            times.append(int(stamp))
                            datas.append(bytes(data))
                        for tid, (times, datas) in runs.items():
                            delivered[tid] += len(times)
                            yield ids[tid], times, datas
            except sqlite3.Error as exc:
                msg = f"{path}: sqlite3 storage stops reading: {exc}; run `cberb bag-repair`"
                raise BagError(msg) from None
            for tid, n in delivered.items():
                if n != table[tid].message_count:
                    msg = (
                        f"{path}: topic {ids[tid]} delivered {n} of the "
                        f"{table[tid].message_count} messages it counts"
                    )
                    raise BagError(msg)


__all__ = ["SQLITE_BATCH", "SqliteBag", "SqliteTopic", "connect", "read_topics"]
