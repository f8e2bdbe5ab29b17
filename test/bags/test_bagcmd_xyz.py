"""`cberb replay` and `cberb allan` of a three-axis unit's bag: each gyro on its own."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cberb_ros import cli
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_axes
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor import RateProfile
from cberb_ros.sensor.budget import budget


@pytest.fixture(scope="module")
def xyz_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, GyroConfig]:
    config = GyroConfig.from_parameters(
        {
            "sensitive_axis": "xyz",
            "device_spread": 0.002,
            "misalignment_std_rad": 1e-3,
            "seed": 3,
            "publish_rate": 200.0,
            "profile": "sine",
            "profile_amplitude": 2.0,
            "profile_period": 2.0,
        },
        source="simulate",
    )
    path = tmp_path_factory.mktemp("xyz") / "b"
    simulate_bag(path, config, duration_s=30.0)
    return path, config


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    code = cli.main([*argv, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_replay_gives_each_axis_its_own_results(
    xyz_bag: tuple[Path, GyroConfig], capsys: pytest.CaptureFixture[str]
) -> None:
    path, config = xyz_bag
    out = _json(capsys, "replay", str(path))
    assert out["sensitive_axis"] == "xyz" and set(out["axes"]) == {"x", "y", "z"}
    assert "samples" not in out  # per gyro, under axes
    setup = config.axes_setup()
    for i, a in enumerate("xyz"):
        r = out["axes"][a]
        assert r["axis"] == a and r["samples"] == 6000
        # The offline inversion at that gyro's own point is what the unit published.
        for topic in ("/rate_estimate", "/imu/data_raw"):
            assert r["offline_vs_online"][topic]["identical"], (a, topic)
        assert r["operating_point"]["vdc_drive_v"] == setup.ops[i].vdc_drive
        assert r["errors"]["offline"]["rms_rad_s"] < 0.05
        assert r["allan"] is not None
    # One axis alone: the one-axis layout, with the axis named.
    one = _json(capsys, "replay", str(path), "--axis", "y", "--no-allan")
    assert one["axis"] == "y" and one["samples"] == 6000
    assert one["offline_vs_online"] == out["axes"]["y"]["offline_vs_online"]
    results = replay_axes(path, allan=False)
    assert [r.axis for r in results.values()] == ["x", "y", "z"]
    # Each gyro's offline series is its own (own device, own stream).
    x, y = results["x"].offline, results["y"].offline
    assert x is not None and y is not None
    assert not np.array_equal(x.rate_rad_s, y.rate_rad_s)


def test_allan_per_axis_against_each_gyros_budget(
    xyz_bag: tuple[Path, GyroConfig], capsys: pytest.CaptureFixture[str]
) -> None:
    path, config = xyz_bag
    setup = config.axes_setup()
    for i, a in enumerate("xyz"):
        out = _json(capsys, "allan", str(path), "--axis", a)
        assert out["axis"] == a and out["samples"] == 6000
        assert out["of"].startswith("rate error against /spin_rate_")  # applied, else cmd
        predicted = budget(setup.ops[i], config.noise, thermal=config.thermal, rate_rad_s=10.0)
        assert out["budget"]["arw_rad_s_per_sqrt_hz"] == pytest.approx(
            predicted.arw_rad_s_per_sqrt_hz, rel=1e-12
        )
    # Without --axis: the x gyro.
    assert _json(capsys, "allan", str(path))["axis"] == "x"


def test_axis_of_a_one_axis_bag_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    simulate_bag(
        tmp_path / "one", GyroConfig(profile=RateProfile("sine", 1.0, 1.0)), duration_s=1.0
    )
    code = cli.main(["replay", str(tmp_path / "one"), "--axis", "y"])
    _, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "modal_frequencies/y" in err


def test_a_bag_without_custom_data_rebuilds_the_unit_from_its_diagnostics(
    xyz_bag: tuple[Path, GyroConfig], tmp_path: Path
) -> None:
    """The unit's status carries device_spread and seed: from the diagnostics alone every
    gyro's device and point are drawn again, and the replay equals the recorded estimates."""
    from cberb_ros.bags import BagReader, BagWriter

    path, config = xyz_bag
    with BagReader(path) as reader:
        raw = reader.read_messages()
        infos = dict(reader.topics)
    bare = tmp_path / "bare"
    with BagWriter(bare) as out:
        for topic, r in raw.items():
            out.add_topic(topic, r.msgtype, qos=infos[topic].offered_qos_profiles)
            out.write_many(topic, r.log_time_ns, r.payloads)
    results = replay_axes(bare, allan=False)
    for a, r in results.items():
        assert r.operating_point_from == "diagnostics"
        assert r.config.seed == 3 and r.config.device_spread == 0.002
        d = r.as_dict()
        assert d["offline_vs_online"]["/imu/data_raw"]["identical"], a
        assert r.op == config.axes_setup().ops["xyz".index(a)]
