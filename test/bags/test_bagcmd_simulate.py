"""`cberb simulate`: gyro_sim's model offline, deterministic, encoded like the typestore."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _resimulate import resimulate

from cberb_ros import cli
from cberb_ros.bags import BagReader, decode_imu, decode_vector3_stamped
from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.config import KEY_OPERATING_POINT, KEY_PARAMETERS, GyroConfig
from cberb_ros.bags.simulate import (
    DEFAULT_START_NS,
    commanded_rates,
    make_simulator,
    make_unit,
    simulate_bag,
)
from cberb_ros.interfaces import (
    AXES,
    DIAGNOSTICS,
    GYRO_TOPICS,
    IMU_DATA_RAW,
    IMU_TEMPERATURE,
    MODAL_FREQUENCIES,
    RATE_ESTIMATE,
    RECORDED_TOPICS,
    SPIN_RATE_APPLIED,
    SPIN_RATE_CMD,
    TOPIC_TYPES,
    axis_frequencies_topic,
    period_ns,
)
from cberb_ros.sensor import RateEstimator, RateProfile
from cberb_ros.sensor.operating import max_rate_rad_s


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    code = cli.main([*argv, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    return json.loads(lines[0])


def frequencies(bag: Path) -> np.ndarray:
    raw = BagReader(bag).read_messages([MODAL_FREQUENCIES])[MODAL_FREQUENCIES]
    return decode_vector3_stamped(raw.payloads).xyz


def test_simulate_cli_writes_every_gyro_topic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = run_json(
        capsys,
        "simulate",
        "--profile",
        "sine",
        "--amplitude",
        "2",
        "--period",
        "1",
        "--duration",
        "2",
        "--rate",
        "200",
        "--seed",
        "4",
        "--output",
        str(tmp_path / "b"),
        "--quiet",
    )
    assert out["samples"] == 400
    assert out["messages"] == {
        SPIN_RATE_CMD: 400,
        SPIN_RATE_APPLIED: 400,
        MODAL_FREQUENCIES: 400,
        IMU_DATA_RAW: 400,
        RATE_ESTIMATE: 400,
        DIAGNOSTICS: 1,
        IMU_TEMPERATURE: 400,
    }
    assert out["operating_point"]["vdc_sense_v"] == 5.0  # mode-matched at the default 5 V
    with BagReader(tmp_path / "b") as reader:
        assert {t: i.msgtype for t, i in reader.topics.items()} == {
            t: TOPIC_TYPES[t] for t in RECORDED_TOPICS
        }
        assert all(i.offered_qos_profiles for i in reader.topics.values())
        custom = reader.read_custom_data()
    config = GyroConfig.from_custom_data(custom)
    assert (config.seed, config.publish_rate, config.profile.kind) == (4, 200.0, "sine")
    assert config.mode_match and config.source == "simulate"
    assert custom["cberb_ros.command"].startswith("cberb simulate --profile sine")
    assert json.loads(custom[KEY_PARAMETERS])["profile_amplitude"] == 2.0


def test_same_seed_same_frequencies_bit_for_bit_and_blocks_do_not_matter(tmp_path: Path) -> None:
    config = GyroConfig(profile=RateProfile("step", 3.0, 0.5), publish_rate=500.0, seed=9)
    simulate_bag(tmp_path / "a", config, duration_s=3.0)
    simulate_bag(tmp_path / "b", config, duration_s=3.0, block=777)
    other = GyroConfig(profile=config.profile, publish_rate=500.0, seed=10)
    simulate_bag(tmp_path / "c", other, duration_s=3.0)
    a, b, c = (frequencies(tmp_path / n) for n in "abc")
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a[:, :2], c[:, :2])
    # And one vectorised call of the model from the seed gives the same numbers.
    m = resimulate(config, commanded_rates(config, 0, a.shape[0]))
    assert np.array_equal(m.lower_hz, a[:, 0]) and np.array_equal(m.upper_hz, a[:, 1])
    assert np.array_equal(m.whirl, a[:, 2])


def test_simulate_matches_gyro_sim_step_by_step(tmp_path: Path) -> None:
    """The node's per-sample path (step) and the bag agree: same model, same stream."""
    config = GyroConfig(profile=RateProfile("sine", 1.5, 0.7), publish_rate=250.0, seed=3)
    simulate_bag(tmp_path / "b", config, duration_s=1.0)
    xyz = frequencies(tmp_path / "b")
    sim = make_simulator(config)
    period = period_ns(config.publish_rate)
    steps = [sim.step(config.profile.at(k * period / 1e9)) for k in range(xyz.shape[0])]
    np.testing.assert_array_equal([s.lower_hz for s in steps], xyz[:, 0])
    np.testing.assert_array_equal([s.upper_hz for s in steps], xyz[:, 1])
    np.testing.assert_array_equal([s.whirl for s in steps], xyz[:, 2])
    # The bag carries its truth as gyro_sim publishes it: the applied rate on the sensitive
    # axis (x here), 0 on the others, on the frequencies' stamps.
    raw = BagReader(tmp_path / "b").read_messages([SPIN_RATE_APPLIED])[SPIN_RATE_APPLIED]
    applied = decode_vector3_stamped(raw.payloads)
    np.testing.assert_array_equal(applied.xyz[:, 0], [s.rate_rad_s for s in steps])
    assert np.all(applied.xyz[:, 1:] == 0.0)
    freq_raw = BagReader(tmp_path / "b").read_messages([MODAL_FREQUENCIES])[MODAL_FREQUENCIES]
    np.testing.assert_array_equal(
        applied.stamp_ns, decode_vector3_stamped(freq_raw.payloads).stamp_ns
    )


def test_payloads_are_the_typestores_bytes_and_follow_rep145(tmp_path: Path) -> None:
    config = GyroConfig(
        profile=RateProfile("ramp", 4.0, 1.0),
        publish_rate=100.0,
        seed=1,
        sensitive_axis="z",
        frame_id="gyro_link",
    )
    simulate_bag(tmp_path / "b", config, duration_s=1.5)
    store = typestore()
    raw = BagReader(tmp_path / "b").read_messages()
    for topic in GYRO_TOPICS:
        msgtype = TOPIC_TYPES[topic]
        for payload in raw[topic].payloads[:: max(1, len(raw[topic]) // 7)]:
            msg = store.deserialize_cdr(payload, msgtype)
            assert bytes(store.serialize_cdr(msg, msgtype)) == payload
    imu = decode_imu(raw[IMU_DATA_RAW].payloads)
    assert imu.frame_id == "gyro_link"
    assert np.all(imu.orientation_cov[:, 0] == -1) and np.all(
        imu.linear_acceleration_cov[:, 0] == -1
    )
    np.testing.assert_array_equal(
        imu.orientation_xyzw, np.tile([0, 0, 0, 1.0], (len(imu.stamp_ns), 1))
    )
    assert np.all(imu.angular_velocity_rad_s[:, :2] == 0)
    assert np.all(imu.angular_velocity_cov[:, [0, 4]] == 1e6)
    assert np.all((imu.angular_velocity_cov[:, 8] > 0) & (imu.angular_velocity_cov[:, 8] < 1))
    # rate_estimate carries rate_estimator's variance: from the measured pair.
    freq = decode_vector3_stamped(raw[MODAL_FREQUENCIES].payloads)
    est = decode_imu(raw[RATE_ESTIMATE].payloads)
    var = RateEstimator(config.operating_point(), config.noise).variance_from_pair(
        freq.xyz[:, 0], freq.xyz[:, 1]
    )
    np.testing.assert_array_equal(est.angular_velocity_cov[:, 8], var)
    period = period_ns(config.publish_rate)
    np.testing.assert_array_equal(
        freq.stamp_ns, DEFAULT_START_NS + np.arange(150, dtype=np.int64) * period
    )
    np.testing.assert_array_equal(raw[MODAL_FREQUENCIES].log_time_ns, freq.stamp_ns)
    diag = store.deserialize_cdr(raw[DIAGNOSTICS].payloads[0], TOPIC_TYPES[DIAGNOSTICS])
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert values["regime"] == "matched" and values["sensitive_axis"] == "z"


def test_applied_rate_is_the_command_clamped_to_the_stable_range(tmp_path: Path) -> None:
    """Beyond the stable range /spin_rate_cmd keeps the command, /spin_rate_applied the clamp."""
    config = GyroConfig(
        profile=RateProfile("constant", 1e6), publish_rate=100.0, seed=2, sensitive_axis="y"
    )
    result = simulate_bag(tmp_path / "b", config, duration_s=0.2)
    assert result.clamped_samples == 20
    raw = BagReader(tmp_path / "b").read_messages([SPIN_RATE_CMD, SPIN_RATE_APPLIED])
    cmd = decode_vector3_stamped(raw[SPIN_RATE_CMD].payloads).xyz
    applied = decode_vector3_stamped(raw[SPIN_RATE_APPLIED].payloads).xyz
    top = max_rate_rad_s(config.operating_point())
    assert np.all(cmd[:, 1] == 1e6)
    np.testing.assert_array_equal(applied[:, 1], np.full(20, top))
    assert np.all(applied[:, [0, 2]] == 0.0) and 9e4 < top < 9.5e4


def test_mismatched_biases_and_ideal_sensor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = run_json(
        capsys,
        "simulate",
        "--profile",
        "constant",
        "--amplitude",
        "20",
        "--duration",
        "0.5",
        "--rate",
        "100",
        "--seed",
        "0",
        "--vdc-drive",
        "10",
        "--vdc-sense",
        "5",
        "--no-noise",
        "--set",
        "youngs_modulus=169e9",
        "--output",
        str(tmp_path / "b"),
        "--quiet",
    )
    assert out["operating_point"]["vdc_drive_v"] == 10.0
    config = GyroConfig.from_custom_data(BagReader(tmp_path / "b").read_custom_data())
    assert not config.mode_match and not config.noise.enabled
    assert config.device.youngs_modulus == 169e9
    est = decode_imu(
        BagReader(tmp_path / "b").read_messages([RATE_ESTIMATE])[RATE_ESTIMATE].payloads
    )
    np.testing.assert_allclose(est.angular_velocity_rad_s[:, 0], 20.0, rtol=1e-9)


def test_progress_bar_goes_to_stderr(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(
        [
            "simulate",
            "--profile",
            "sine",
            "--duration",
            "0.2",
            "--rate",
            "100",
            "--output",
            str(tmp_path / "b"),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0
    assert "cberb simulate" in err and "sample" in err
    assert "message_count: 120" in out  # 20 samples x 6 topics, no diagnostics before 1 s


def test_simulate_replay_and_the_cli_do_not_import_rclpy() -> None:
    import subprocess
    import sys

    code = (
        "import sys, cberb_ros.cli, cberb_ros.bags.commands, cberb_ros.bags.simulate,"
        " cberb_ros.bags.replay;"
        "cberb_ros.cli.build_parser();"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in {'rclpy', 'rosidl_runtime_py'});"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# The three-axis unit -------------------------------------------------------------------------
def test_xyz_simulate_writes_each_axis_and_matches_the_unit_step_by_step(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`cberb simulate --sensitive-axis xyz`: three frequency topics, one Imu with the three
    rates and variances, each gyro's own device; the unit's per-sample path (gyro_sim's)
    gives the same numbers bit for bit."""
    out = run_json(
        capsys,
        "simulate",
        "--profile",
        "sine",
        "--amplitude",
        "1.5",
        "--period",
        "0.7",
        "--duration",
        "1.5",
        "--rate",
        "250",
        "--seed",
        "3",
        "--sensitive-axis",
        "xyz",
        "--device-spread",
        "0.002",
        "--misalignment-std",
        "1e-3",
        "--set",
        "misalignment_rad=1e-3,0,0,0,0,-1e-3",
        "--output",
        str(tmp_path / "b"),
        "--quiet",
    )
    axes = [axis_frequencies_topic(a) for a in AXES]
    assert out["messages"] == {
        SPIN_RATE_CMD: 375,
        SPIN_RATE_APPLIED: 375,
        **dict.fromkeys(axes, 375),
        IMU_DATA_RAW: 375,
        RATE_ESTIMATE: 375,
        DIAGNOSTICS: 1,
        IMU_TEMPERATURE: 375,
    }
    with BagReader(tmp_path / "b") as reader:
        raw = reader.read_messages()
        config = GyroConfig.from_custom_data(reader.read_custom_data())
    assert config.three_axes and config.device_spread == 0.002
    assert config.misalignment_rad == (1e-3, 0.0, 0.0, 0.0, 0.0, -1e-3)
    unit = make_unit(config)
    period = period_ns(config.publish_rate)
    steps = []
    for k in range(375):
        r = config.profile.at(k * period / 1e9)
        steps.append(unit.step(r, r, r))
    imu = decode_imu(raw[IMU_DATA_RAW].payloads)
    est = decode_imu(raw[RATE_ESTIMATE].payloads)
    applied = decode_vector3_stamped(raw[SPIN_RATE_APPLIED].payloads).xyz
    for i, topic in enumerate(axes):
        # What each gyro applied on its own axis: the body rate through the misalignment.
        np.testing.assert_array_equal([s[i].rate_rad_s for s in steps], applied[:, i])
        xyz = decode_vector3_stamped(raw[topic].payloads).xyz
        np.testing.assert_array_equal([s[i].lower_hz for s in steps], xyz[:, 0])
        np.testing.assert_array_equal([s[i].upper_hz for s in steps], xyz[:, 1])
        np.testing.assert_array_equal([s[i].whirl for s in steps], xyz[:, 2])
        np.testing.assert_array_equal(
            [s[i].rate_estimate_rad_s for s in steps], imu.angular_velocity_rad_s[:, i]
        )
        np.testing.assert_array_equal(
            est.angular_velocity_rad_s[:, i], imu.angular_velocity_rad_s[:, i]
        )
        # Each gyro's own variance (the unit's step refreshes it within 0.1 %).
        np.testing.assert_allclose(
            [s[i].rate_variance for s in steps], imu.angular_velocity_cov[:, 4 * i], rtol=3e-3
        )
        estimator = RateEstimator(unit.setup.ops[i], config.noise)
        np.testing.assert_array_equal(
            est.angular_velocity_cov[:, 4 * i], estimator.variance_from_pair(xyz[:, 0], xyz[:, 1])
        )
    assert len({float(imu.angular_velocity_cov[-1, 4 * i]) for i in range(3)}) == 3
    store = typestore()
    diag = store.deserialize_cdr(raw[DIAGNOSTICS].payloads[0], TOPIC_TYPES[DIAGNOSTICS])
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert values["sensitive_axis"] == "xyz"
    for i, a in enumerate(AXES):
        assert float(values[f"{a}.vdc_drive_v"]) == pytest.approx(unit.setup.ops[i].vdc_drive)
    op_summary = json.loads(BagReader(tmp_path / "b").read_custom_data()[KEY_OPERATING_POINT])
    assert op_summary["axes"]["z"]["misalignment_rad"] == list(unit.setup.angles_rad(2))


def test_xyz_refused_device_names_its_axis(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = cli.main(
        [
            "simulate",
            "--profile",
            "sine",
            "--duration",
            "0.1",
            "--sensitive-axis",
            "xyz",
            "--device-spread",
            "0.05",
            "--seed",
            "1",
            "--output",
            str(tmp_path / "b"),
            "--quiet",
        ]
    )
    _, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "axis x (device_spread=0.05, seed=1)" in err
    assert not (tmp_path / "b").exists()
