"""A bag cut short: bag-repair counts what it could not keep, replay claims nothing unmatched."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cberb_ros import cli
from cberb_ros.bags import BagReader, BagWriter
from cberb_ros.bags.metadata import load_metadata_dict, topics_from_dict
from cberb_ros.bags.replay import replay_bag
from cberb_ros.interfaces import IMU_DATA_RAW, RATE_ESTIMATE

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sine_mode_matched"


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, json.loads(out) if code == 0 and "--json" in argv else {}, err


@pytest.fixture
def cut_bag(tmp_path: Path) -> tuple[Path, dict[str, int]]:
    """A copy of the sample bag with its .mcap cut to two thirds; the topics' counts before."""
    bag = tmp_path / "cut"
    shutil.copytree(SAMPLE, bag)
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])
    before = {
        t.name: t.message_count for t in topics_from_dict(load_metadata_dict(bag / "metadata.yaml"))
    }
    return bag, before


def test_repair_reports_the_messages_after_the_cut_by_topic(
    cut_bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, before = cut_bag
    code, report, err = _run(capsys, "bag-repair", str(bag), "--json")
    assert code == 0, err
    kept = report["messages"]
    expected = {t: n - kept.get(t, 0) for t, n in before.items() if n > kept.get(t, 0)}
    assert expected, "a cut to two thirds loses messages"
    assert report["messages_lost"] == expected
    assert report["messages_lost_from"] == "metadata.yaml"
    assert sum(expected.values()) + report["message_count"] == sum(before.values())


def test_human_repair_line_names_each_topic_that_lost_messages(
    cut_bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, before = cut_bag
    code = cli.main(["bag-repair", str(bag)])
    out, err = capsys.readouterr()
    assert code == 0, err
    line = next(x for x in out.splitlines() if x.startswith("messages lost: "))
    assert "against metadata.yaml" in line, line
    lost_total = int(line.removeprefix("messages lost: ").split(",")[0].split()[0])
    assert lost_total > 0, line
    for topic in before:
        if f"{topic} " in line:
            break
    else:
        raise AssertionError(f"no topic named in {line!r}")


def test_replay_after_repair_keeps_its_keys(
    cut_bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, _ = cut_bag
    assert _run(capsys, "bag-repair", str(bag), "--json")[0] == 0
    code, result, err = _run(capsys, "replay", str(bag), "--json", "--no-allan")
    assert code == 0, err
    for topic, agree in result["offline_vs_online"].items():
        keys = {"messages", "matched", "unmatched", "before_record", "identical"}
        assert keys <= set(agree), (topic, agree)
        assert not agree["identical"] or agree["matched"] > 0, agree


@pytest.fixture
def no_estimates(tmp_path: Path) -> Path:
    """The sample bag with its /rate_estimate topic kept and every message of it gone."""
    bag = tmp_path / "no_estimates"
    reader = BagReader(SAMPLE)
    raw = reader.read_messages()
    with BagWriter(bag) as out:
        for key, value in reader.read_custom_data().items():
            out.set_custom_data(key, value)
        for topic, r in raw.items():
            out.add_topic(topic, r.msgtype)
            if topic != RATE_ESTIMATE:
                out.write_many(topic, r.log_time_ns, r.payloads)
    reader.close()
    return bag


def test_replay_calls_a_topic_without_matches_not_identical(
    no_estimates: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, result, err = _run(capsys, "replay", str(no_estimates), "--json", "--no-allan")
    assert code == 0, err
    sections = [result["offline_vs_online"]]
    # Both paths of the replay: block by block and the whole bag at once.
    for block_samples in (64, None):
        sections.append(
            replay_bag(no_estimates, block_samples=block_samples).as_dict()["offline_vs_online"]
        )
    for section in sections:
        agree = section[RATE_ESTIMATE]
        assert agree["matched"] == 0 and agree["messages"] == 0, agree
        assert agree["identical"] is False, agree
        assert section[IMU_DATA_RAW]["identical"] is True, section[IMU_DATA_RAW]
