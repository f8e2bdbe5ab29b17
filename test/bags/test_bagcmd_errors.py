"""Bad input to the bag subcommands: one line on stderr naming the problem, exit code 2."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from _cli import fails

from cberb_ros.bags import BagWriter
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor import RateProfile

CBERB = shutil.which("cberb") or str(Path(sys.executable).with_name("cberb"))


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bad")
    (root / "empty").mkdir()
    (root / "notes.txt").write_text("not a bag\n")
    (root / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x07" * 100)
    (root / "dir_with_junk").mkdir()
    (root / "dir_with_junk" / "readme.md").write_text("hello")
    with BagWriter(root / "other_topics") as bag:
        bag.add_topic("/chatter", "std_msgs/msg/String")
        bag.write("/chatter", 1, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00\x00")
    simulate_bag(root / "good", GyroConfig(profile=RateProfile("sine")), duration_s=0.1)
    return {p.name: p for p in root.iterdir()}


@pytest.mark.parametrize("command", ["replay", "play", "bag-repair"])
def test_missing_path(command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = fails(capsys, command, str(tmp_path / "nope"))
    assert "nope" in line
    assert ("no such bag" if command != "bag-repair" else "not a bag directory") in line


@pytest.mark.parametrize("command", ["replay", "play", "bag-repair"])
def test_empty_directory(
    command: str, bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(capsys, command, str(bags["empty"]))
    assert ("empty directory" if command != "bag-repair" else "no .mcap file") in line


@pytest.mark.parametrize("name", ["notes.txt", "junk.mcap", "dir_with_junk"])
@pytest.mark.parametrize("command", ["replay", "play"])
def test_not_a_bag(
    command: str, name: str, bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(capsys, command, str(bags[name]))
    assert name in line


def test_bag_without_the_gyro_topics(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(capsys, "replay", str(bags["other_topics"]))
    assert "/modal_frequencies" in line and "/chatter" in line


def test_play_unknown_topic_and_bad_rate(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert "/nope" in fails(capsys, "play", str(bags["good"]), "--topics", "/nope")
    assert "'0'" in fails(capsys, "play", str(bags["good"]), "--rate", "0")


def test_record_into_an_existing_directory(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert "exists" in fails(capsys, "record", str(bags["good"]), "--duration", "1")
    assert "'-1'" in fails(capsys, "record", str(bags["empty"]) + "_x", "--duration", "-1")


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--vdc-drive", "40", "--vdc-sense", "5"], "pull-in"),
        (["--mode-match", "--vdc-drive", "10"], "--mode-match"),
        (["--amplitude", "nan"], "'nan'"),
        (["--period", "0"], "'0'"),
        (["--rate", "0"], "'0'"),
        (["--seed", "-3"], "-3"),
        (["--set", "youngs_modulus=-1"], "youngs_modulus"),
        (["--white-noise", "-1"], "'-1'"),
        (["--set", "input=imu"], "no truth topic"),
        (["--set", "input=gazebo"], "allowed: command, imu, odometry"),
    ],
)
def test_simulate_bad_options(
    extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(
        capsys,
        "simulate",
        "--profile",
        "sine",
        "--duration",
        "1",
        "--output",
        str(tmp_path / "out"),
        "--quiet",
        *extra,
    )
    assert needle in line
    assert not (tmp_path / "out").exists(), "nothing is written for bad input"


def test_simulate_refuses_an_existing_output_and_unknown_profile(
    bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["simulate", "--duration", "1", "--quiet"]
    assert "exists" in fails(capsys, *base, "--profile", "sine", "--output", str(bags["good"]))
    assert "'wobble'" in fails(
        capsys, *base, "--profile", "wobble", "--output", str(tmp_path / "x")
    )


def test_console_script_exit_code_and_one_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [CBERB, "replay", str(tmp_path / "missing")], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "missing" in proc.stderr
