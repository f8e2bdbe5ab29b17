"""Bags written by other tools replay: rosbags (MCAP, sqlite3), mcap's writer (zstd, lz4).

The messages are a simulated gyro's (a mismatched operating point, 9 V drive / 6 V sense,
far from the defaults, so a wrong operating point shows); each writer writes them as that
tool does, and the operating point comes from each source in turn: the bag's custom_data,
gyro_sim's recorded diagnostics, its recorded parameter events, or the flags alone. The
offline inversion must then equal the recorded online estimates bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _foreign import WRITERS, parameter_event

from cberb_ros import cli
from cberb_ros.bags import BagReader
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.replay_source import PARAMETER_EVENT, OperatingPointFlags
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.interfaces import DIAGNOSTICS, GYRO_TOPICS, MODAL_FREQUENCIES
from cberb_ros.sensor import RateProfile

CONFIG = GyroConfig(
    mode_match=False,
    vdc_drive=9.0,
    vdc_sense=6.0,
    profile=RateProfile("sine", 5.0, 1.0, 20.0),
    publish_rate=200.0,
    seed=4,
)
FLAGS = ["--vdc-drive", "9", "--vdc-sense", "6"]


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The simulated messages by topic, the bag's custom_data, and a parameter event."""
    path = tmp_path_factory.mktemp("src") / "sim"
    simulate_bag(path, CONFIG, duration_s=3.0)
    with BagReader(path) as reader:
        raw = reader.read_messages(list(GYRO_TOPICS))
        custom = reader.read_custom_data()
    messages = {t: (r.msgtype, r.log_time_ns, r.payloads) for t, r in raw.items()}
    first = int(raw[MODAL_FREQUENCIES].log_time_ns[0])
    # gyro_sim declares its parameters at start-up, before its first sample.
    events = [parameter_event("/gyro_sim", CONFIG.parameters(), first - 10**9)]
    return {"messages": messages, "custom": custom, "events": events, "first": first}


def _messages(source: dict[str, Any], *, diagnostics: bool, events: bool) -> dict[str, Any]:
    out = dict(source["messages"])
    if not diagnostics:
        out.pop(DIAGNOSTICS)
    if events:
        out["/parameter_events"] = (
            PARAMETER_EVENT,
            np.array([source["first"] - 10**9], np.int64),
            source["events"],
        )
    return out


SOURCES = {
    # source: (custom_data?, diagnostics?, parameter events?, flags)
    "custom_data": (True, True, True, []),
    "diagnostics": (False, True, True, []),
    "parameter_events": (False, False, True, []),
    "flags": (False, False, False, FLAGS),
}


@pytest.mark.parametrize("where", list(SOURCES))
@pytest.mark.parametrize("writer", list(WRITERS))
def test_foreign_bag_replays_with_its_operating_point_from_each_source(
    writer: str,
    where: str,
    source: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    custom, diag, events, flags = SOURCES[where]
    bag = WRITERS[writer](
        tmp_path / "bag",
        _messages(source, diagnostics=diag, events=events),
        source["custom"] if custom else {},
    )
    code = cli.main(["replay", str(bag), "--json", *flags])
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["operating_point_from"] == where
    assert result["damaged"] is None and not result["truncated"]
    assert result["operating_point"]["vdc_drive_v"] == 9.0
    assert result["operating_point"]["vdc_sense_v"] == 6.0
    assert result["samples"] == result["valid_samples"] == 600
    for topic in ("/rate_estimate", "/imu/data_raw"):
        agree = result["offline_vs_online"][topic]
        assert agree["identical"] and agree["matched"] == 600, (topic, agree)
    assert result["command_source"] == "/spin_rate_cmd"
    assert result["errors"]["offline"]["rms_rad_s"] < 0.5


def test_no_operating_point_names_what_is_missing(
    source: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = WRITERS["rosbags-mcap"](
        tmp_path / "bare", _messages(source, diagnostics=False, events=False), {}
    )
    assert cli.main(["replay", str(bag), "--json"]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and "Traceback" not in err
    line = lines[0]
    assert "operating point unknown" in line
    for needle in ("custom_data", DIAGNOSTICS, "/parameter_events", "--vdc-sense", "--set"):
        assert needle in line, needle


def test_flags_override_the_bag(source: dict[str, Any], tmp_path: Path) -> None:
    bag = WRITERS["mcap-zstd"](
        tmp_path / "bag", _messages(source, diagnostics=True, events=False), source["custom"]
    )
    result = replay_bag(bag, flags=OperatingPointFlags(vdc_sense=6.5))
    assert result.operating_point_from == "custom_data+flags"
    assert result.config.vdc_sense == 6.5 and result.config.vdc_drive == 9.0
    agree = result.metrics["offline_vs_online"]["/rate_estimate"]
    assert not agree["identical"], "another operating point gives other rates"
    # --set takes any gyro_sim setting; --mode-match with --vdc-drive is refused.
    matched = replay_bag(bag, flags=OperatingPointFlags(assignments=("mode_match=true",)))
    assert matched.config.mode_match
    with pytest.raises(ValueError, match="--mode-match"):
        replay_bag(bag, flags=OperatingPointFlags(vdc_drive=9.0, mode_match=True))


def test_remapped_and_namespaced_topics(
    source: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    msgs = source["messages"]
    two = {
        "/left/modal_frequencies": msgs[MODAL_FREQUENCIES],
        "/left/spin_rate_cmd": msgs["/spin_rate_cmd"],
        "/left/imu/data": msgs["/imu/data_raw"],  # remapped, as for robot_localization
        "/right/modal_frequencies": msgs[MODAL_FREQUENCIES],
        DIAGNOSTICS: msgs[DIAGNOSTICS],
    }
    bag = WRITERS["rosbags-mcap"](tmp_path / "two", two, {})
    assert cli.main(["replay", str(bag)]) == 2
    err = capsys.readouterr().err
    assert "several gyros" in err and "--topics" in err and len(err.strip().splitlines()) == 1
    code = cli.main(
        ["replay", str(bag), "--json", "--topics", "/left/modal_frequencies", "/left/imu/data"]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["operating_point_from"] == "diagnostics"
    assert result["online_topic"] == "/imu/data_raw"
    assert result["offline_vs_online"]["/imu/data_raw"]["identical"]
    assert result["command_source"] == "/spin_rate_cmd"  # found in the gyro's namespace
