"""Topics of an encoding the package does not decode: read, counted and repaired as bytes.

A simulated bag is written again by ``mcap``'s writer with one topic's channel in another
message encoding (as rosbag2 does with another serializer) and its channels without QoS
metadata. The reader and bag-repair take it as it is; ``cberb replay`` and ``cberb allan``
refuse, in one line naming topic and encoding, only when they must decode that topic.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer
from rosbags.rosbag2 import Reader

from cberb_ros import cli
from cberb_ros.bags import BagReader
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.interfaces import IMU_DATA_RAW, MODAL_FREQUENCIES
from cberb_ros.sensor import RateProfile

CONFIG = GyroConfig(profile=RateProfile("sine", 2.0, 1.0), publish_rate=200.0, seed=3)


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _rewrite(bag: Path, encodings: dict[str, str], *, qos: bool) -> dict[str, int]:
    """The bag's .mcap written again by mcap's writer; messages per topic."""
    (path,) = bag.glob("*.mcap")
    with BagReader(bag) as reader:
        raw = reader.read_messages()
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        for topic, r in raw.items():
            schema = schemas[r.msgtype]
            sid = writer.register_schema(schema.name, schema.encoding, schema.data)
            meta = {"offered_qos_profiles": ""} if qos else {}
            cid = writer.register_channel(topic, encodings.get(topic, "cdr"), sid, meta)
            for t, payload in zip(r.log_time_ns.tolist(), r.payloads, strict=True):
                writer.add_message(cid, t, payload, t)
        writer.finish()
    return {t: len(r) for t, r in raw.items()}


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("opaque") / "sim"
    simulate_bag(bag, CONFIG, duration_s=1.0)
    return bag


def _copy(sim: Path, target: Path) -> Path:
    target.mkdir()
    for p in sim.iterdir():
        (target / p.name).write_bytes(p.read_bytes())
    return target


def test_opaque_topic_is_read_counted_and_left_intact(
    sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _copy(sim, tmp_path / "bag")
    counts = _rewrite(bag, {"/diagnostics": "wrong_format"}, qos=True)
    with BagReader(bag) as reader:
        assert reader.topics["/diagnostics"].serialization_format == "wrong_format"
        assert {t: i.message_count for t, i in reader.topics.items()} == counts
        raw = reader.read_messages(["/diagnostics"])
        assert len(raw["/diagnostics"]) == counts["/diagnostics"] and not reader.damage
    (mcap_file,) = bag.glob("*.mcap")
    before = hashlib.sha256(mcap_file.read_bytes()).hexdigest()
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["rewritten_files"] == [] and report["message_count"] == sum(counts.values())
    assert hashlib.sha256(mcap_file.read_bytes()).hexdigest() == before
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    formats = {
        e["topic_metadata"]["name"]: e["topic_metadata"]["serialization_format"]
        for e in info["topics_with_message_count"]
    }
    assert formats["/diagnostics"] == "wrong_format"
    # replay does not need the diagnostics when custom_data holds the operating point
    code, out, err = _run(capsys, "replay", str(bag), "--json", "--no-allan")
    assert code == 0, err


@pytest.mark.parametrize(
    ("command", "topic"), [("replay", MODAL_FREQUENCIES), ("allan", IMU_DATA_RAW)]
)
def test_a_needed_topic_of_another_encoding_is_refused_in_one_line(
    command: str, topic: str, sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _copy(sim, tmp_path / "bag")
    _rewrite(bag, {topic: "json"}, qos=True)
    code, out, err = (
        _run(capsys, command, str(bag), "--topic", topic)
        if command == "allan"
        else (_run(capsys, command, str(bag)))
    )
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and topic in lines[0] and "'json'" in lines[0], err


def test_channels_without_qos_leave_a_bag_rosbags_reads(
    sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """metadata.yaml's QoS text is rebuilt to the channels' (none): rosbags matches them."""
    bag = _copy(sim, tmp_path / "bag")
    counts = _rewrite(bag, {}, qos=False)
    with Reader(bag) as reader:
        assert sum(1 for _ in reader.messages()) < sum(counts.values())  # the mismatch
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["was_damaged"] and report["rewritten_files"] == []
    with Reader(bag) as reader:
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == sum(counts.values())
    assert not json.loads(_run(capsys, "bag-repair", str(bag), "--json")[1])["was_damaged"]
