"""rosbag2 sqlite3 bags in full: every row read, counts as delivered, split bags as one.

The bags are written by ``rosbags`` (its Writer, sqlite3 storage) and then given what real
bags show: a metadata.yaml whose offered-QoS text differs from the database's (through
rosbags such a topic reads as empty), two files of one bag, damage inside a database.
``bag-repair`` checks each file with SQLite and leaves intact ones alone; what it writes
reads back in rosbags.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from cberb_ros import cli
from cberb_ros.bags import BagReader
from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.errors import BagError

TOPICS = {"/a": 300, "/b": 200}


def _qos(depth: int) -> Qos:
    inf = QosTime(sec=9223372036, nsec=854775807)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        inf,
        inf,
        QosLiveliness.AUTOMATIC,
        inf,
        avoid_ros_namespace_conventions=False,
    )


def _payload(i: int) -> bytes:
    store = typestore()
    msg = store.types["std_msgs/msg/String"](data=f"m{i}")
    return bytes(store.serialize_cdr(msg, "std_msgs/msg/String"))


def write_bag(path: Path, start_ns: int = 0) -> dict[str, list[tuple[int, bytes]]]:
    """A rosbags sqlite3 bag of TOPICS (QoS depth 7 in the database); its messages."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    out: dict[str, list[tuple[int, bytes]]] = {t: [] for t in TOPICS}
    with writer:
        conns = {
            t: writer.add_connection(
                t, "std_msgs/msg/String", typestore=typestore(), offered_qos_profiles=[_qos(7)]
            )
            for t in TOPICS
        }
        for topic, n in TOPICS.items():
            for i in range(n):
                stamp = start_ns + i * 1_000_000 + (topic == "/b")
                writer.write(conns[topic], stamp, _payload(i))
                out[topic].append((stamp, _payload(i)))
    return out


def _edit_metadata(bag: Path, edit: object) -> None:
    meta = bag / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    edit(info["rosbag2_bagfile_information"])  # type: ignore[operator]
    meta.write_text(yaml.safe_dump(info))


def _other_qos(info: dict) -> None:
    for entry in info["topics_with_message_count"]:
        entry["topic_metadata"]["offered_qos_profiles"] = [_qos_dict(3)]


def _qos_dict(depth: int) -> dict:
    inf = {"sec": 9223372036, "nsec": 854775807}
    return {
        "history": "keep_last",
        "depth": depth,
        "reliability": "reliable",
        "durability": "volatile",
        "deadline": inf,
        "lifespan": inf,
        "liveliness": "automatic",
        "liveliness_lease_duration": inf,
        "avoid_ros_namespace_conventions": False,
    }


def _ours(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    with BagReader(bag) as reader:
        counts = {t: i.message_count for t, i in reader.topics.items()}
        raw = reader.read_messages()
    out = {t: list(zip(r.log_time_ns.tolist(), r.payloads, strict=True)) for t, r in raw.items()}
    assert counts == {t: len(v) for t, v in out.items()}  # counts are what is delivered
    return out


def _rosbags_count(bag: Path) -> int:
    with Reader(bag) as reader:
        return sum(1 for _ in reader.messages())


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_every_row_whatever_metadata_qos_says(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    want = write_bag(bag)
    _edit_metadata(bag, _other_qos)
    assert _rosbags_count(bag) == 0  # rosbags matches the topics by QoS text: none
    assert _ours(bag) == want


def test_split_bag_reads_as_one(tmp_path: Path) -> None:
    first, second = write_bag(tmp_path / "p0"), write_bag(tmp_path / "p1", start_ns=10**9)
    bag = tmp_path / "bag"
    bag.mkdir()
    for part in ("p0", "p1"):
        shutil.copy(tmp_path / part / f"{part}.db3", bag / f"{part}.db3")
    meta = yaml.safe_load((tmp_path / "p0" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = ["p0.db3", "p1.db3"]
    for entry in info["topics_with_message_count"]:
        entry["message_count"] *= 2
    info["message_count"] *= 2
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    got = _ours(bag)
    assert got == {t: first[t] + second[t] for t in TOPICS}
    assert _rosbags_count(bag) == 2 * sum(TOPICS.values())


def test_repair_leaves_an_intact_bag_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    write_bag(bag)
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in bag.iterdir()}
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert not report["was_damaged"] and report["message_count"] == sum(TOPICS.values())
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in bag.iterdir()}
    assert after == before


def test_repair_rebuilds_metadata_qos_from_the_database(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    want = write_bag(bag)
    _edit_metadata(bag, _other_qos)
    db = hashlib.sha256((bag / "bag.db3").read_bytes()).hexdigest()
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["was_damaged"] and report["rewritten_files"] == []
    assert hashlib.sha256((bag / "bag.db3").read_bytes()).hexdigest() == db
    assert _rosbags_count(bag) == sum(TOPICS.values())
    assert _ours(bag) == want


def test_repair_recovers_what_sqlite_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    write_bag(bag)
    db = bag / "bag.db3"
    with sqlite3.connect(db) as conn:
        page = conn.execute("PRAGMA page_size").fetchone()[0]
    data = bytearray(db.read_bytes())
    pages = len(data) // page
    at = page * (pages // 2)  # a page in the messages' b-tree
    data[at : at + page] = np.random.default_rng(19).integers(0, 256, page, np.uint8).tobytes()
    db.write_bytes(bytes(data))
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["was_damaged"] and report["rewritten_files"] == [str(db)]
    assert (bag / "bag.db3.damaged").exists()
    kept = report["message_count"]
    assert 0 < kept <= sum(TOPICS.values())
    assert _rosbags_count(bag) == kept
    assert sum(len(v) for v in _ours(bag).values()) == kept
    again = json.loads(_run(capsys, "bag-repair", str(bag), "--json")[1])
    assert not again["was_damaged"]


def test_repair_says_in_one_line_when_sqlite_cannot_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "bag"
    write_bag(bag)
    db = bag / "bag.db3"
    db.write_bytes(b"\x00" * 100 + db.read_bytes()[100:])  # the database header is gone
    code, out, err = _run(capsys, "bag-repair", str(bag))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "bag.db3" in err, err
    with pytest.raises(BagError, match=r"bag\.db3"):
        BagReader(bag)
