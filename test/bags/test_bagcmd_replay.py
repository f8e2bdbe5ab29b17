"""`cberb replay`: offline inversion, comparison metrics, truncated bags, plot, JSON keys."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from cberb_ros import cli
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.replay_metrics import error_stats, tracking_lag_s
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor import NoiseSettings, RateProfile

TOP_KEYS = {
    "bag",
    "source",
    "seed",
    "profile",
    "publish_rate_hz",
    "sensitive_axis",
    "operating_point",
    "topics",
    "truncated",
    "truncation",
    "recovered_message_count",
    "samples",
    "valid_samples",
    "duration_s",
    "online_topic",
    "command_source",
    "operating_point_from",
    "damaged",
    "offline_vs_online",
    "errors",
    "latency",
    "allan",
    "command_clamped_samples",
    "messages_read",
    "elapsed_s",
    "messages_per_s",
    "plot",
}
ERROR_KEYS = {
    "n",
    "rms_rad_s",
    "bias_rad_s",
    "std_rad_s",
    "max_abs_error_rad_s",
    "scale_factor_error",
}


@pytest.fixture(scope="module")
def sine_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "sine"
    config = GyroConfig(profile=RateProfile("sine", 2.0, 1.0), publish_rate=1000.0, seed=5)
    simulate_bag(path, config, duration_s=8.0, chunk_size_bytes=16 * 1024)
    return path


def replay_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[dict, str]:
    code = cli.main(["replay", *argv, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    return json.loads(lines[0]), err


def test_replay_json_keys_identity_and_metrics(
    sine_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot = tmp_path / "replay.png"
    out, err = replay_json(capsys, str(sine_bag), "--plot", str(plot))
    assert set(out) == TOP_KEYS
    assert err == ""
    assert out["operating_point_from"] == "custom_data" and out["damaged"] is None
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:4] == b"\x89PNG"
    assert out["samples"] == out["valid_samples"] == 8000
    assert out["online_topic"] == "/rate_estimate" and out["command_source"] == "/spin_rate_applied"
    for topic in ("/rate_estimate", "/imu/data_raw"):
        agree = out["offline_vs_online"][topic]
        assert agree["identical"] and agree["matched"] == 8000 and agree["max_abs_diff_rad_s"] == 0
    for which in ("offline", "online"):
        stats = out["errors"][which]
        assert set(stats) == ERROR_KEYS and stats["n"] == 8000
    assert out["errors"]["offline"] == out["errors"]["online"]
    e = out["errors"]["offline"]
    # Error = tracker lag (2.7 samples at 1 kHz: 2 rad/s x 2 pi x 2.7 ms = 0.034 rad/s
    # amplitude) plus noise (~4 mrad/s): bounded, unbiased, scale factor near 1.
    assert 0.015 < e["rms_rad_s"] < 0.035 and abs(e["bias_rad_s"]) < 2e-3
    assert e["max_abs_error_rad_s"] < 0.06 and abs(e["scale_factor_error"]) < 2e-3
    # The first-order tracker's delay phi / (1 - phi) samples, phi = exp(-2 pi 50 / 1000).
    phi = math.exp(-2 * math.pi * 50 / 1000)
    assert out["latency"]["tracking_lag_s"] == pytest.approx(phi / (1 - phi) * 1e-3, rel=0.05)
    assert out["latency"]["online_log_minus_stamp"]["max_s"] == 0.0
    allan = out["allan"]
    assert len(allan["tau_s"]) == len(allan["adev_rad_s"]) > 5
    assert all(a > 0 for a in allan["adev_rad_s"])
    assert out["messages_read"] == 4 * 8000 and out["messages_per_s"] > 0


def test_human_output_is_a_short_table(sine_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["replay", str(sine_bag), "--no-allan"]) == 0
    out, _ = capsys.readouterr()
    assert "offline vs /rate_estimate: identical=True" in out
    assert "allan" not in out and len(out.splitlines()) < 20


def test_truncated_bag_replays_what_survives(
    sine_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "cut"
    shutil.copytree(sine_bag, bag)
    mcap = bag / "sine_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: int(mcap.stat().st_size * 0.5)])
    out, err = replay_json(capsys, str(bag))
    assert out["truncated"] and len(out["truncation"]) == 1
    assert 0 < out["samples"] < 8000
    assert out["recovered_message_count"] > 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "truncated" in lines[0] and str(out["samples"]) in lines[0]
    agree = out["offline_vs_online"]["/rate_estimate"]
    assert agree["messages"] > 1000 and agree["unmatched"] == 0
    assert agree["max_abs_diff_rad_s"] == 0.0, "what survives is still inverted exactly"


def test_bag_of_another_tool_without_the_operating_point(
    sine_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cberb_ros.bags import BagReader, BagWriter

    raw = BagReader(sine_bag).read_messages(["/modal_frequencies"])["/modal_frequencies"]
    with BagWriter(tmp_path / "foreign") as bag:
        bag.add_topic("/modal_frequencies", "geometry_msgs/msg/Vector3Stamped")
        bag.write_many("/modal_frequencies", raw.log_time_ns, raw.payloads)
    assert cli.main(["replay", str(tmp_path / "foreign")]) == 2
    _, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and "operating point" in err


def test_profile_start_is_found_without_spin_rate_cmd(tmp_path: Path) -> None:
    """A live, profile-driven gyro_sim publishes no command: the profile stands in for it."""
    from cberb_ros.bags import BagReader, BagWriter

    config = GyroConfig(
        profile=RateProfile("sine", 2.0, 1.0),
        publish_rate=200.0,
        seed=2,
        noise=NoiseSettings(white_noise_hz_per_sqrt_hz=1e-5),
    )
    simulate_bag(tmp_path / "full", config, duration_s=4.0)
    reader = BagReader(tmp_path / "full")
    raw = reader.read_messages(["/modal_frequencies", "/rate_estimate"])
    cut = 137  # the recording starts mid-stream, at an arbitrary phase
    with BagWriter(tmp_path / "live") as bag:
        for key, value in reader.read_custom_data().items():
            bag.set_custom_data(key, value)
        bag.set_custom_data("cberb_ros.source", "record")
        for topic, r in raw.items():
            bag.add_topic(topic, r.msgtype)
            bag.write_many(topic, r.log_time_ns[cut:], r.payloads[cut:])
    full = replay_bag(tmp_path / "full")
    live = replay_bag(tmp_path / "live")
    assert live.command_source.startswith("profile sine")
    assert live.command is not None and full.command is not None
    # Fitted start: the lag is absorbed, so the error is at most the full bag's.
    np.testing.assert_allclose(live.command, full.command[cut:], atol=0.02)
    assert (
        live.metrics["errors"]["offline"]["rms_rad_s"]
        <= full.metrics["errors"]["offline"]["rms_rad_s"]
    )


def test_error_stats_and_lag_against_closed_forms() -> None:
    t = np.arange(20_000) / 1000.0
    ref = 2.0 * np.sin(2 * np.pi * t)
    est = 1.01 * ref + 0.003
    s = error_stats(est, ref)
    assert s["scale_factor_error"] == pytest.approx(0.01, rel=1e-9)
    assert s["bias_rad_s"] == pytest.approx(0.003, rel=1e-6)
    assert s["max_abs_error_rad_s"] == pytest.approx(0.023, rel=1e-3)
    constant = error_stats(np.full(10, 2.2), np.full(10, 2.0))
    assert constant["scale_factor_error"] == pytest.approx(0.1)
    delayed = 2.0 * np.sin(2 * np.pi * (t - 0.0123))
    assert tracking_lag_s(ref, delayed, 1e-3) == pytest.approx(0.0123, abs=2e-4)
    assert tracking_lag_s(np.ones(100), np.ones(100), 1e-3) is None


def test_replay_scores_against_the_applied_rate_where_the_bag_has_it(tmp_path: Path) -> None:
    """Beyond the stable range /spin_rate_cmd holds 1e6 rad/s while the sensor was given the
    clamp: replay scores against /spin_rate_applied (the truth the bag carries), not the
    command; a bag without it (made before the topic existed) falls back to the command."""
    config = GyroConfig(
        profile=RateProfile("constant", 1e6),
        publish_rate=200.0,
        seed=2,
        noise=NoiseSettings(enabled=False),
    )
    simulate_bag(tmp_path / "clamped", config, duration_s=2.0)
    result = replay_bag(tmp_path / "clamped", allan=False)
    assert result.command_source == "/spin_rate_applied"
    top = result.as_dict()["operating_point"]["max_rate_rad_s"]
    assert result.metrics["command_clamped_samples"] == 0  # the truth is clamped already
    e = result.metrics["errors"]["offline"]
    # The ideal sensor inverts the applied rate to rounding (relative 1e-9 of 9.2e4 rad/s).
    assert e["n"] == 400 and e["max_abs_error_rad_s"] < 1e-9 * top, e
    # Same bag without /spin_rate_applied: the held command, 1e6 rad/s, is what it scores.
    from cberb_ros.bags import BagReader, BagWriter
    from cberb_ros.interfaces import SPIN_RATE_APPLIED, TOPIC_TYPES

    with BagReader(tmp_path / "clamped") as reader:
        custom = reader.read_custom_data()
        raw = reader.read_messages([t for t in reader.topics if t != SPIN_RATE_APPLIED])
    with BagWriter(tmp_path / "older") as bag:
        for key, value in custom.items():
            bag.set_custom_data(key, value)
        for topic, msgs in raw.items():
            bag.add_topic(topic, TOPIC_TYPES[topic])
            bag.write_many(topic, msgs.log_time_ns, msgs.payloads)
    older = replay_bag(tmp_path / "older", allan=False)
    assert older.command_source == "/spin_rate_cmd"
    assert older.metrics["command_clamped_samples"] == 400
    assert older.metrics["errors"]["offline"]["bias_rad_s"] == pytest.approx(top - 1e6, rel=1e-9)
