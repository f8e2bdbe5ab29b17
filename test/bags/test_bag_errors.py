"""BagReader and repair_bag refuse what is not a bag, with the path in the message."""

from __future__ import annotations

from pathlib import Path

import pytest

from cberb_ros.bags import VECTOR3_STAMPED, BagError, BagReader, BagWriter, QosProfile, repair_bag


def _small_bag(path: Path) -> Path:
    with BagWriter(path) as bag:
        bag.add_topic("/v", VECTOR3_STAMPED)
        bag.write("/v", 5, b"\x00\x01\x00\x00" + bytes(40))
    return path


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"nope: no such bag"):
        BagReader(tmp_path / "nope")


def test_empty_directory(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"empty: empty directory"):
        BagReader(tmp_path / "empty")


def test_directory_that_is_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match=r"d: not a bag \(no metadata.yaml and no .mcap"):
        BagReader(tmp_path / "d")


def test_file_that_is_not_mcap(tmp_path: Path) -> None:
    f = tmp_path / "x.mcap"
    f.write_bytes(b"SQLite format 3\x00" + bytes(100))
    with pytest.raises(BagError, match=r"x.mcap: not an MCAP file"):
        BagReader(f)
    d = tmp_path / "bag"
    d.mkdir()
    (d / "bag_0.mcap").write_text("definitely not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(d)


def test_metadata_naming_a_missing_file(tmp_path: Path) -> None:
    bag = _small_bag(tmp_path / "b")
    (bag / "b_0.mcap").rename(bag / "elsewhere.bin")
    with pytest.raises(BagError, match="missing storage files"):
        BagReader(bag)


def test_garbage_metadata(tmp_path: Path) -> None:
    bag = _small_bag(tmp_path / "b")
    (bag / "metadata.yaml").write_text("::: [unclosed")
    # The .mcap files are read as they are; the reader says what is wrong and what fixes it.
    reader = BagReader(bag)
    assert "metadata.yaml: cannot read bag metadata" in reader.metadata_problem
    assert f"cberb bag-repair {bag}" in reader.metadata_problem
    assert reader.topics["/v"].message_count == 1
    # repair replaces an unreadable metadata.yaml
    report = repair_bag(bag)
    assert dict(report.messages_per_topic) == {"/v": 1}
    assert BagReader(bag).topics["/v"].message_count == 1


def test_unknown_topic(tmp_path: Path) -> None:
    bag = _small_bag(tmp_path / "b")
    with pytest.raises(BagError, match=r"no topic \['/w'\] \(topics: \['/v'\]\)"):
        BagReader(bag).read_messages(["/w"])


def test_repair_refuses_non_bags(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="not a bag directory"):
        repair_bag(tmp_path / "missing")
    (tmp_path / "d").mkdir()
    with pytest.raises(BagError, match=r"no .mcap file to repair"):
        repair_bag(tmp_path / "d")


def test_qos_validation() -> None:
    with pytest.raises(BagError, match=r"reliability 'sometimes' is not one of"):
        QosProfile(reliability="sometimes")
    with pytest.raises(BagError, match="depth -1"):
        QosProfile(depth=-1)


def test_bag_error_is_a_value_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        BagReader(tmp_path / "missing")
    assert issubclass(BagError, ValueError)
