"""`cberb allan`: the IEEE 952 report of a gyro bag and of any IMU bag, Kalibr file, plot.

An IMU bag written by rosbags (sqlite3) and by mcap's writer carries a synthetic white rate
noise of known density on one axis: the report must read it back. A simulated gyro bag at
a constant rate gives the report of its rate error, the same as replay's ``allan`` object.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from _foreign import WRITERS

from cberb_ros import cli
from cberb_ros.bags.cdr import encode_imu, split_rows
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.interfaces import IMU
from cberb_ros.sensor import RateProfile

KEYS = {
    "tau_s",
    "adev_rad_s",
    "arw_rad_s_per_sqrt_hz",
    "arw_deg_per_sqrt_h",
    "bias_instability_rad_s",
    "bias_instability_deg_per_h",
    "rate_random_walk_rad_s_per_sqrt_s",
    "grade",
}
DENSITY = 1e-4  # rad/s/sqrt(Hz): 0.34 deg/sqrt(h), tactical grade
RATE_HZ = 400.0


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _imu_messages(n: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    stamps = 1_700_000_000 * 10**9 + np.arange(n, dtype=np.int64) * round(1e9 / RATE_HZ)
    gyro = np.zeros((n, 3))
    gyro[:, 2] = 0.01 + rng.normal(size=n) * DENSITY * math.sqrt(RATE_HZ)  # yaw axis
    gyro[:, 0] = rng.normal(size=n) * 10 * DENSITY * math.sqrt(RATE_HZ)
    rows = split_rows(
        encode_imu(
            stamps,
            "imu_link",
            np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
            np.zeros((n, 9)),
            gyro,
            np.zeros((n, 9)),
            np.zeros((n, 3)),
            np.zeros((n, 9)),
        )
    )
    return {"/imu/data": (IMU, stamps, rows)}


@pytest.mark.parametrize("writer", ["rosbags-sqlite3", "mcap-lz4"])
def test_any_imu_bag(writer: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = WRITERS[writer](tmp_path / "imu", _imu_messages(2**17, 1), {})
    kalibr = tmp_path / "imu.yaml"
    code, out, err = _run(
        capsys, "allan", str(bag), "--axis", "z", "--kalibr", str(kalibr), "--json"
    )
    assert code == 0, err
    report = json.loads(out)
    assert set(report) >= KEYS
    assert (report["topic"], report["axis"], report["of"]) == ("/imu/data", "z", "rate")
    assert report["rate_hz"] == pytest.approx(RATE_HZ)
    assert report["arw_rad_s_per_sqrt_hz"] == pytest.approx(DENSITY, rel=0.06)
    assert report["arw_deg_per_sqrt_h"] == pytest.approx(DENSITY * 180 / math.pi * 60, rel=0.06)
    assert report["rate_random_walk_rad_s_per_sqrt_s"] is None
    assert report["bias_instability_rad_s"] is None and report["grade"] == "tactical"
    imu = yaml.safe_load(kalibr.read_text())
    assert imu["gyroscope_noise_density"] == report["arw_rad_s_per_sqrt_hz"]
    assert imu["gyroscope_random_walk"] > 0  # an upper bound, said so in a comment
    assert "upper bound" in kalibr.read_text()
    assert (imu["rostopic"], imu["update_rate"]) == ("/imu/data", report["rate_hz"])
    # The x axis carries ten times the noise.
    x = json.loads(_run(capsys, "allan", str(bag), "--axis", "x", "--json")[1])
    assert x["arw_rad_s_per_sqrt_hz"] == pytest.approx(10 * DENSITY, rel=0.06)


@pytest.fixture(scope="module")
def gyro_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("allan") / "constant"
    config = GyroConfig(profile=RateProfile("constant", 1.0), publish_rate=200.0, seed=8)
    simulate_bag(path, config, duration_s=300.0)
    return path


def test_gyro_bag_report_plot_and_replay_agree(
    gyro_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot = tmp_path / "allan.png"
    code, out, err = _run(capsys, "allan", str(gyro_bag), "--plot", str(plot), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["topic"] == "/rate_estimate" and report["axis"] == "x"
    assert report["of"] == "rate error against /spin_rate_applied"
    assert report["samples"] == 60_000 and report["damaged"] is None
    assert report["arw_rad_s_per_sqrt_hz"] > 0 and report["grade"] in ("rate", "tactical")
    assert plot.read_bytes()[:4] == b"\x89PNG" and plot.stat().st_size > 10_000
    # replay scores the offline inversion, which equals /rate_estimate bit for bit.
    allan = replay_bag(gyro_bag).metrics["allan"]
    for key in KEYS - {"tau_s", "adev_rad_s", "grade"}:
        if report[key] is None:
            assert allan[key] is None, key
        else:
            assert allan[key] == pytest.approx(report[key], rel=1e-9), key
    assert allan["grade"] == report["grade"]
    # The human form is a short table.
    code, out, _ = _run(capsys, "allan", str(gyro_bag))
    assert code == 0 and "angle random walk" in out and len(out.splitlines()) < 12


def test_gyro_bag_report_agrees_with_the_budget(
    gyro_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`cberb allan` of a simulated bag reads back the ARW `cberb budget` predicts for it."""
    code, out, err = _run(capsys, "allan", str(gyro_bag), "--json")
    assert code == 0, err
    report = json.loads(out)
    code, out, err = _run(capsys, "budget", "--omega", "1.0", "--json")
    assert code == 0, err
    predicted = json.loads(out)
    assert report["budget"]["rate_rad_s"] == 1.0
    assert report["budget"]["arw_rad_s_per_sqrt_hz"] == pytest.approx(
        predicted["arw_rad_s_per_sqrt_hz"], rel=1e-12
    )
    # 5 minutes at 200 Hz: the -1/2 slope read at 1 s within 10 % of the budget.
    assert report["arw_rad_s_per_sqrt_hz"] == pytest.approx(
        predicted["arw_rad_s_per_sqrt_hz"], rel=0.10
    )


def test_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    msgs = _imu_messages(100, 2)
    two = {**msgs, "/imu2": msgs["/imu/data"]}
    bag = WRITERS["rosbags-mcap"](tmp_path / "two", two, {})
    code, _, err = _run(capsys, "allan", str(bag))
    assert code == 2 and "--topic" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "allan", str(bag), "--topic", "/nope")
    assert code == 2 and "/nope" in err
    code, _, err = _run(capsys, "allan", str(bag), "--axis", "w")
    assert code == 2 and "'w'" in err
    none = WRITERS["rosbags-mcap"](
        tmp_path / "none",
        {"/chatter": ("geometry_msgs/msg/Vector3Stamped", msgs["/imu/data"][1][:3], [b""] * 3)},
        {},
    )
    code, _, err = _run(capsys, "allan", str(none))
    assert code == 2 and "no sensor_msgs/msg/Imu topic" in err
    code, _, err = _run(capsys, "allan", str(tmp_path / "missing"))
    assert code == 2 and "missing" in err
