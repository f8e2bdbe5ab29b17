"""bag-repair of rosbag2's sqlite3 storage: SQLite's own check, then what SQLite still reads.

Each ``.db3`` file is checked with ``PRAGMA integrity_check``. A file that checks is left as
it is. A file that does not is rebuilt next to it: its tables created as the original
declares them (rosbag2's layout when that declaration is lost), every row SQLite still
reads copied over (the messages in runs by id, skipping the runs it cannot read), and the
original kept as ``<name>.db3.damaged``. A file SQLite cannot open at all, or whose topics
are lost, is refused in one line. metadata.yaml is rebuilt from the files' topics tables,
and only when it disagrees with them.
"""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Mapping
from contextlib import closing
from pathlib import Path, PurePath
from typing import Any

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import Damage
from cberb_ros.bags.metadata import (
    METADATA_FILE,
    BagMetadata,
    TopicRecord,
    parse_qos,
    write_metadata,
)
from cberb_ros.bags.repair import FileRepair, RepairReport, free_name, same_content
from cberb_ros.bags.sqlite_storage import SqliteTopic, connect, read_topics

# rosbag2's sqlite3 tables, for a file whose own declarations are lost.
_ROSBAG2_TABLES = {
    "topics": (
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
        "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL, "
        "type_description_hash TEXT NOT NULL)"
    ),
    "messages": (
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, "
        "timestamp INTEGER NOT NULL, data BLOB NOT NULL)"
    ),
}
_RUN = 1024  # messages copied per query; a run that fails is retried row by row


def integrity(path: Path) -> str:
    """``""`` when SQLite's integrity check passes, else its first complaint.

    Raises:
        BagError: SQLite cannot open the file as a database at all.
    """
    with closing(connect(path)) as conn:
        try:
            rows = conn.execute("PRAGMA integrity_check").fetchall()
        except sqlite3.DatabaseError as exc:
            return str(exc)
    first = rows[0][0] if rows else b"no answer"
    text = first.decode("utf-8", "replace") if isinstance(first, bytes) else str(first)
    return "" if text == "ok" and len(rows) == 1 else text


def _tables(conn: sqlite3.Connection) -> list[tuple[str, str]]:
    """(name, CREATE statement) of the original's tables and indexes, in creation order."""
    try:
        rows = conn.execute(
            "SELECT name, sql FROM sqlite_master WHERE sql IS NOT NULL AND name NOT LIKE "
            "'sqlite_%' ORDER BY rowid"
        ).fetchall()
    except sqlite3.DatabaseError:
        rows = []
    out = [(_str(n), _str(sql)) for n, sql in rows]
    names = {n for n, _ in out}
    out += [(n, sql) for n, sql in _ROSBAG2_TABLES.items() if n not in names]
    return out


def _str(value: Any) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def _copy_messages(src: sqlite3.Connection, dst: sqlite3.Connection) -> int:
    """Copy every message row SQLite reads, in runs by id; the number of unreadable rows."""
    try:
        top = src.execute("SELECT max(id) FROM messages").fetchone()[0] or 0
    except sqlite3.DatabaseError:
        top = None
    lost, at = 0, 0
    insert = "INSERT INTO messages(id, topic_id, timestamp, data) VALUES (?, ?, ?, ?)"
    select = "SELECT id, topic_id, timestamp, data FROM messages WHERE id > ? ORDER BY id LIMIT ?"
    while True:
        try:
            rows = src.execute(select, (at, _RUN)).fetchall()
        except sqlite3.DatabaseError:
            if top is None:
                return lost  # cannot say where the readable rows resume
            # Row by row over the next run: keep what reads.
            for rid in range(at + 1, min(at + _RUN, top) + 1):
                try:
                    row = src.execute(
                        "SELECT id, topic_id, timestamp, data FROM messages WHERE id = ?", (rid,)
                    ).fetchone()
                except sqlite3.DatabaseError:
                    lost += 1
                    continue
                if row is not None:
                    dst.execute(insert, row)
            at = min(at + _RUN, top)
            if at >= top:
                return lost
            continue
        if not rows:
            return lost
        dst.executemany(insert, rows)
        at = int(rows[-1][0])


def _rebuild(path: Path, reason: str) -> tuple[Path, Path, list[Damage]]:
    """Copy what SQLite reads of ``path`` into a new file; (target, tmp, what was lost)."""
    tmp = path.with_name(path.name + ".repairing")
    tmp.unlink(missing_ok=True)
    damage = [Damage(path, 0, 0, "records", f"integrity check: {reason}", None, None)]
    with closing(connect(path)) as src, closing(sqlite3.connect(tmp)) as dst:
        try:
            read_topics(src, path)
        except BagError as exc:
            msg = f"{path}: sqlite3 storage damaged ({reason}) and its topics are lost: {exc}"
            raise BagError(msg) from None
        for name, sql in _tables(src):
            try:
                dst.execute(sql)
            except sqlite3.Error:  # a declaration damaged in place: rosbag2's, if it has one
                if name in _ROSBAG2_TABLES:
                    dst.execute(_ROSBAG2_TABLES[name])
        for name, _ in _tables(src):
            if name == "messages" or not _is_table(src, name):
                continue
            try:
                rows = src.execute(f'SELECT * FROM "{name}"').fetchall()
            except sqlite3.DatabaseError as exc:
                damage.append(Damage(path, 0, 0, "records", f"table {name}: {exc}", {}, {}))
                continue
            if rows:
                marks = ",".join("?" * len(rows[0]))
                dst.executemany(f'INSERT INTO "{name}" VALUES ({marks})', rows)
        if lost := _copy_messages(src, dst):
            damage.append(Damage(path, 0, 0, "records", f"{lost} unreadable message rows"))
        dst.commit()
    return path, tmp, damage


def _is_table(conn: sqlite3.Connection, name: str) -> bool:
    try:
        row = conn.execute("SELECT type FROM sqlite_master WHERE name = ?", (name,)).fetchone()
    except sqlite3.DatabaseError:
        return name in _ROSBAG2_TABLES
    return row is not None and _str(row[0]) == "table"


def _time_range(path: Path) -> tuple[int | None, int | None]:
    with closing(connect(path)) as conn:
        lo, hi = conn.execute("SELECT min(timestamp), max(timestamp) FROM messages").fetchone()
    return lo, hi


def repair_sqlite_bag(bag: Path, old: Mapping[str, Any] | None, problem: str) -> RepairReport:
    """Check and, where needed, rebuild the sqlite3 files of ``bag``; see the module.

    Raises:
        BagError: No .db3 file, or one SQLite cannot open or whose topics are lost.
    """
    listed = [bag / PurePath(str(n)).name for n in (old or {}).get("relative_file_paths") or []]
    found = sorted(bag.glob("*.db3"))
    files = [f for f in listed if f.exists()] + [f for f in found if f not in listed]
    if not files:
        msg = f"{bag}: no .db3 file to repair"
        raise BagError(msg)
    reports: list[FileRepair] = []
    pending: list[tuple[Path, Path]] = []
    for file in files:
        reason = integrity(file)
        damage: list[Damage] = []
        if reason:
            target, tmp, damage = _rebuild(file, reason)
            pending.append((target, tmp))
        reports.append(FileRepair(file, bool(reason), tuple(damage)))
    rewritten, damaged = [], []
    for file, tmp in pending:  # the originals are replaced once every copy is complete
        target = free_name(file.with_name(file.name + ".damaged"))
        os.replace(file, target)
        os.replace(tmp, file)
        rewritten.append(file)
        damaged.append(target)
    metadata, per_file = _metadata(files, old)
    reports = [
        FileRepair(r.path, r.rewritten, r.damage, None, counts)
        for r, counts in zip(reports, per_file, strict=True)
    ]
    if not problem and old is not None and not same_content(old, metadata):
        problem = f"{bag / METADATA_FILE}: its topics, counts or files disagree with the files"
    if problem or rewritten:
        write_metadata(bag, metadata)
    return RepairReport(
        path=bag,
        messages_per_topic={t.name: t.message_count for t in metadata.topics},
        rewritten_files=tuple(rewritten),
        damaged_files=tuple(damaged),
        files=tuple(reports),
        metadata_problem=problem,
    )


def _metadata(
    files: list[Path], old: Mapping[str, Any] | None
) -> tuple[BagMetadata, list[dict[str, int]]]:
    """metadata.yaml from the files' topics tables (``custom_data`` kept from the old one)."""
    topics: dict[str, SqliteTopic] = {}
    per_file: list[dict[str, int]] = []
    starts, ends = [], []
    for f in files:
        with closing(connect(f)) as conn:
            table = read_topics(conn, f)
        counts: dict[str, int] = {}
        for t in table.values():
            counts[t.name] = counts.get(t.name, 0) + t.message_count
            seen = topics.get(t.name)
            n = t.message_count + (seen.message_count if seen else 0)
            topics[t.name] = SqliteTopic(
                t.name,
                t.msgtype,
                t.serialization_format,
                t.offered_qos_profiles,
                t.type_description_hash,
                n,
            )
        per_file.append(counts)
        lo, hi = _time_range(f)
        if lo is not None and hi is not None:
            starts.append(int(lo))
            ends.append(int(hi))
    records = []
    for t in topics.values():
        try:
            qos = parse_qos(t.offered_qos_profiles) if t.offered_qos_profiles else ()
        except BagError:
            qos = ()
        records.append(
            TopicRecord(
                t.name,
                t.msgtype,
                qos,
                t.type_description_hash,
                t.serialization_format,
                t.message_count,
                qos_yaml=t.offered_qos_profiles if qos else "",
            )
        )
    start = min(starts) if starts else 0
    custom = old.get("custom_data") if old else None
    meta = BagMetadata(
        relative_file_paths=tuple(f.name for f in files),
        topics=tuple(records),
        starting_time_ns=start,
        duration_ns=max(ends) - start if ends else 0,
        custom_data={str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {},
        file_message_counts=tuple(sum(c.values()) for c in per_file),
        storage_identifier="sqlite3",
    )
    return meta, per_file


__all__ = ["integrity", "repair_sqlite_bag"]
