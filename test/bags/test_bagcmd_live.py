"""`cberb record` and `cberb play` against live nodes started through their console scripts.

Each test runs on its own ROS domain: the Makefile's ROS_DOMAIN_ID plus a fixed offset, so
the node tests (which share the base domain) never see these processes.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from _resimulate import resimulate_recording  # noqa: E402
from _rosutil import Proc, kill_recording_and_repair, replay_cli  # noqa: E402
from _rosutil import script as _script  # noqa: E402
from _tolerance import bag_rate_tolerance_rad_s  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.bags import BagReader, decode_imu, decode_vector3_stamped  # noqa: E402
from cberb_ros.bags.config import GyroConfig  # noqa: E402
from cberb_ros.bags.replay import replay_bag  # noqa: E402
from cberb_ros.interfaces import period_ns  # noqa: E402

pytestmark = pytest.mark.ros

DEADLINE_S = 30.0  # discovery between processes takes 2-3 s; allow for a loaded machine
DOMAIN_OFFSET = 120
BAGS = Path(__file__).resolve().parents[2] / "bags"
GYRO_ARGS = [
    "-p",
    "profile:=sine",
    "-p",
    "profile_amplitude:=2.0",
    "-p",
    "profile_period:=1.0",
    "-p",
    "publish_rate:=200.0",
    "-p",
    "seed:=11",
]


def _domain(k: int) -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    base = int(env) if env else 60
    return (base + DOMAIN_OFFSET + k) % 230


@pytest.fixture(scope="module")
def live_gyro(tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    """gyro_sim (sine profile) and a following rate_estimator on a private domain."""
    domain = _domain(0)
    logs = tmp_path_factory.mktemp("nodes")
    procs = [
        Proc([_script("gyro_sim"), "--ros-args", *GYRO_ARGS], domain, logs / "gyro_sim.log"),
        Proc([_script("rate_estimator")], domain, logs / "rate_estimator.log"),
    ]
    try:
        yield domain
    finally:
        for p in procs:
            p.stop()


def _recorded_enough(rec: Proc, messages: int, topics: int = 6) -> Callable[[], bool]:
    """``topics`` have delivered and ``messages`` are written. A profile-driven gyro_sim and
    rate_estimator give six of the default topics (no command), rate_estimate the last."""

    def pred() -> bool:
        prog = rec.progress()
        return prog is not None and prog[2] >= topics and prog[0] >= messages

    return pred


def _check_replay_and_resimulation(bag: Path) -> None:
    result = replay_bag(bag)
    agree = result.metrics["offline_vs_online"]
    for topic in ("/rate_estimate", "/imu/data_raw"):
        assert agree[topic]["matched"] > 50
        assert agree[topic]["max_abs_diff_rad_s"] == 0.0, "same code path, same numbers"
    assert result.metrics["errors"]["offline"]["rms_rad_s"] < 0.05
    with BagReader(bag) as reader:
        config = GyroConfig.from_custom_data(reader.read_custom_data())
        raw = reader.read_messages(["/modal_frequencies", "/spin_rate_applied"])
    freqs = decode_vector3_stamped(raw["/modal_frequencies"].payloads)
    index, stream = resimulate_recording(config, freqs.stamp_ns, freqs.xyz[:, 0])
    np.testing.assert_array_equal(stream.lower_hz[index], freqs.xyz[:, 0])
    np.testing.assert_array_equal(stream.upper_hz[index], freqs.xyz[:, 1])
    np.testing.assert_array_equal(stream.whirl[index], freqs.xyz[:, 2])
    # The bag carries its own truth: the rate the node applied, on the samples' grid.
    applied = decode_vector3_stamped(raw["/spin_rate_applied"].payloads)
    inside = (applied.stamp_ns >= freqs.stamp_ns[0]) & (applied.stamp_ns <= freqs.stamp_ns[-1])
    assert inside.sum() > 50
    k = (applied.stamp_ns[inside] - freqs.stamp_ns[0]) // period_ns(config.publish_rate)
    np.testing.assert_array_equal(
        applied.xyz[inside, config.axis_index], stream.rate_rad_s[index[0] + k]
    )


def test_record_then_ctrl_c_gives_a_clean_bag(live_gyro: int, tmp_path: Path) -> None:
    bag = tmp_path / "rec"
    rec = Proc([_script("cberb"), "record", str(bag), "--json"], live_gyro, tmp_path / "r.log")
    # 1500 messages (about 1.2 s of six topics at 200 Hz): rate_estimate, the last to match,
    # then holds well over the 50 the replay check asks for even when it joined 0.5 s late.
    rec.wait_for(_recorded_enough(rec, 1500), "6 topics and 1500 messages recorded")
    code, out = rec.stop(signal.SIGINT)
    assert code == 0, rec.lines[-5:]
    result = json.loads(out)
    assert result["stopped_by"] == "SIGINT"
    assert result["operating_point_from"] == "parameters of /gyro_sim"
    assert set(result["messages"]) >= {
        "/modal_frequencies",
        "/imu/data_raw",
        "/rate_estimate",
        "/diagnostics",
    }
    assert result["missing_topics"] == ["/spin_rate_cmd"]  # a profile-driven gyro_sim
    with BagReader(bag) as reader:
        assert not reader.truncated
        counts = {t: i.message_count for t, i in reader.topics.items()}
        qos = reader.topics["/modal_frequencies"].offered_qos_profiles
        config = GyroConfig.from_custom_data(reader.read_custom_data())
    assert counts == result["messages"]
    assert qos and qos[0].reliability == "reliable"
    assert (config.seed, config.profile.kind, config.publish_rate) == (11, "sine", 200.0)
    with Reader(bag) as reader:  # rosbags agrees: metadata.yaml and summary are final
        assert reader.message_count == result["message_count"]
    _check_replay_and_resimulation(bag)


def test_sigkill_then_bag_repair_recovers_what_was_flushed(live_gyro: int, tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    rec = Proc([_script("cberb"), "record", str(bag)], live_gyro, tmp_path / "k.log")
    # As in test_record_then_ctrl_c_gives_a_clean_bag: enough that rate_estimate, the last
    # topic to match, holds over the 50 estimates the replay check asks for.
    rec.wait_for(_recorded_enough(rec, 1500), "6 topics and 1500 messages recorded")
    written, flushed, report = kill_recording_and_repair(rec, bag)
    assert flushed == written, "the recorder flushes before it reports"
    assert report["was_damaged"]
    assert report["message_count"] >= 0.99 * written, (report["message_count"], written)
    with BagReader(bag) as reader:
        assert not reader.truncated
        assert reader.read_custom_data()["cberb_ros.source"] == "record"
    _check_replay_and_resimulation(bag)
    replayed = replay_cli(bag)  # the command line too (exit code 0); the long run: test/soak
    assert not replayed["truncated"] and replayed["samples"] > 0


def _probe(domain: int) -> tuple[Any, Node, SingleThreadedExecutor]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("bag_play_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return ctx, node, ex


def test_play_into_a_live_rate_estimator(tmp_path: Path) -> None:
    """The mismatched bag: rate_estimator follows the player's (bag's) operating point.

    Its estimates equal the recorded ones within the bag's rate tolerance (``_tolerance``;
    bit for bit on the machine that wrote the bag).
    """
    domain = _domain(1)
    bag = BAGS / "step_mismatched"
    tolerance = bag_rate_tolerance_rad_s(bag)
    recorded = decode_imu(
        BagReader(bag).read_messages(["/rate_estimate"])["/rate_estimate"].payloads
    )
    expected = dict(
        zip(recorded.stamp_ns.tolist(), recorded.angular_velocity_rad_s[:, 0].tolist(), strict=True)
    )
    log_times = (
        BagReader(bag).read_messages(["/modal_frequencies"])["/modal_frequencies"].log_time_ns
    )
    est = Proc(
        [_script("rate_estimator"), "--ros-args", "-p", "simulator_node:=/cberb_player"],
        domain,
        tmp_path / "est.log",
    )
    ctx, node, ex = _probe(domain)
    exact: list[int] = []
    clocks: list[int] = []

    def on_estimate(msg: Imu) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        want = expected.get(stamp)
        if want is not None and abs(want - msg.angular_velocity.x) <= tolerance:
            exact.append(stamp)

    def on_clock(msg: Clock) -> None:
        clocks.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Imu, "/rate_estimate", on_estimate, qos)
    node.create_subscription(Clock, "/clock", on_clock, qos)
    player = Proc(
        [
            _script("cberb"),
            "play",
            str(bag),
            "--topics",
            "/modal_frequencies",
            "--loop",
            "--rate",
            "2",
            "--json",
        ],
        domain,
        tmp_path / "play.log",
    )
    try:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline and (len(exact) < 100 or len(clocks) < 10):
            ex.spin_once(timeout_sec=0.05)
            assert player.popen.poll() is None, player.lines[-5:]
        assert len(exact) >= 100, (
            f"{len(exact)} estimates within {tolerance:.3g} rad/s of the recorded ones, "
            f"{len(clocks)} clocks; "
            f"player: {player.lines[-3:]}; rate_estimator: {est.lines[-3:]}"
        )
        assert len(clocks) >= 10 and all(log_times[0] <= c <= log_times[-1] for c in clocks)
    finally:
        code, out = player.stop(signal.SIGINT)
        est.stop()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()
    assert code == 0, player.lines[-5:]
    result = json.loads(out)
    assert result["stopped_by"] == "SIGINT" and result["parameters_declared"]
    assert result["published"]["/modal_frequencies"] >= 100


SOURCE_TOPICS = [
    "/modal_frequencies",
    "/imu/data_raw",
    "/rate_estimate",
    "/diagnostics",
    "/parameter_events",
]


def _derived(bag: Path, target: Path, drop: set[str]) -> Path:
    """The recorder's messages again, without ``drop`` and without the operating point."""
    from cberb_ros.bags import BagWriter

    with BagReader(bag) as reader:
        raw = reader.read_messages([t for t in reader.topics if t not in drop])
        infos = dict(reader.topics)
    with BagWriter(target) as out:
        for topic, r in raw.items():
            out.add_topic(topic, r.msgtype, qos=infos[topic].offered_qos_profiles)
            out.write_many(topic, r.log_time_ns, r.payloads)
    return target


def test_recording_replays_with_its_operating_point_from_each_source(tmp_path: Path) -> None:
    """A `cberb record` bag of a live gyro_sim at 7 V sense: custom_data, its diagnostics,
    its parameter events and the flags each give the operating point.

    gyro_sim's own declaration events are published before DDS discovery has matched a
    recorder started earlier, so a probe publishes the same declaration for ``/gyro_sim``
    (the values gyro_sim is started with) before gyro_sim starts, as a recorder that won
    that race would have recorded them.
    """
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue

    from cberb_ros.bags.replay_source import OperatingPointFlags
    from cberb_ros.sensor.settings import GYRO_SIM, defaults

    domain = _domain(2)
    bag = tmp_path / "rec"
    rec = Proc(
        [_script("cberb"), "record", str(bag), "--topics", *SOURCE_TOPICS, "--json"],
        domain,
        tmp_path / "rec.log",
    )
    values = defaults(GYRO_SIM) | {
        "profile": "sine",
        "profile_amplitude": 2.0,
        "profile_period": 1.0,
        "publish_rate": 200.0,
        "seed": 11,
        "vdc_sense": 7.0,
    }

    def as_value(v: Any) -> ParameterValue:
        if isinstance(v, bool):
            return ParameterValue(type=1, bool_value=v)
        if isinstance(v, int):
            return ParameterValue(type=2, integer_value=v)
        if isinstance(v, float):
            return ParameterValue(type=3, double_value=v)
        if isinstance(v, tuple):
            return ParameterValue(type=8, double_array_value=[float(x) for x in v])
        return ParameterValue(type=4, string_value=str(v))

    event = ParameterEvent(
        node="/gyro_sim",
        new_parameters=[Parameter(name=k, value=as_value(v)) for k, v in values.items()],
    )
    ctx, node, ex = _probe(domain)
    nodes: list[Proc] = []
    try:
        pub = node.create_publisher(ParameterEvent, "/parameter_events", 10)

        def publish_for(seconds: float, until: Callable[[], bool] = lambda: False) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end and not until():
                pub.publish(event)
                ex.spin_once(timeout_sec=0.1)

        # Long enough for discovery to match the probe and the recorder, then on while
        # gyro_sim starts (same values: no change), until its frequencies are recorded.
        publish_for(3.0)
        args = [*GYRO_ARGS, "-p", "vdc_sense:=7.0"]
        nodes.append(Proc([_script("gyro_sim"), "--ros-args", *args], domain, tmp_path / "g.log"))
        nodes.append(Proc([_script("rate_estimator")], domain, tmp_path / "e.log"))
        # The recorder counts a topic once subscribed: keep the event coming until
        # rate_estimator really publishes (it starts and syncs after gyro_sim) and the
        # recorder has three topics.
        from sensor_msgs.msg import Imu

        seen: list[Any] = []
        node.create_subscription(Imu, "/rate_estimate", seen.append, 100)
        publish_for(
            DEADLINE_S,
            lambda: len(seen) >= 300 and (rec.progress() or (0, 0, 0))[2] >= 3,
        )
        assert len(seen) >= 300, f"rate_estimator published {len(seen)} estimates"
        rec.wait_for(_recorded_enough(rec, 800, 5), "5 topics and 800 messages recorded")
        code, _ = rec.stop(signal.SIGINT)
        assert code == 0, rec.lines[-5:]
    finally:
        for p in nodes:
            p.stop()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()

    cases = {
        "custom_data": (bag, None),
        "diagnostics": (_derived(bag, tmp_path / "diag", set()), None),
        "parameter_events": (_derived(bag, tmp_path / "events", {"/diagnostics"}), None),
        "flags": (
            _derived(bag, tmp_path / "bare", {"/diagnostics", "/parameter_events"}),
            OperatingPointFlags(vdc_sense=7.0),
        ),
    }
    for expected, (path, flags) in cases.items():
        result = replay_bag(path, flags=flags)
        assert result.operating_point_from == expected, path
        assert result.config.vdc_sense == 7.0 and result.config.mode_match
        agree = result.metrics["offline_vs_online"]
        for topic in ("/rate_estimate", "/imu/data_raw"):
            assert agree[topic]["matched"] > 100, (expected, topic, agree[topic])
            assert agree[topic]["max_abs_diff_rad_s"] == 0.0, (expected, topic, agree[topic])


def test_record_of_the_three_axis_unit_keeps_each_axis(tmp_path: Path) -> None:
    """gyro_sim and rate_estimator with sensitive_axis xyz: `cberb record` takes the three
    frequency topics (not missing /modal_frequencies), the configuration rebuilds the unit,
    and re-running it from the seed gives every recorded pair of every axis bit for bit."""
    from cberb_ros.bags.simulate import make_unit
    from cberb_ros.interfaces import NS_PER_S, axis_frequencies_topic, period_ns

    domain = _domain(3)
    xyz = ["-p", "sensitive_axis:=xyz", "-p", "device_spread:=0.002"]
    procs = [
        Proc([_script("gyro_sim"), "--ros-args", *GYRO_ARGS, *xyz], domain, tmp_path / "g.log"),
        Proc(
            [_script("rate_estimator"), "--ros-args", "-p", "seed:=11", *xyz],
            domain,
            tmp_path / "e.log",
        ),
    ]
    bag = tmp_path / "rec"
    ctx, probe, ex = _probe(domain)
    try:
        # Record once rate_estimator publishes (it starts after gyro_sim and syncs with it).
        got: list[Any] = []
        probe.create_subscription(Imu, "/rate_estimate", got.append, 10)
        deadline = time.monotonic() + DEADLINE_S
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        assert got, "rate_estimator published nothing"
        rec = Proc([_script("cberb"), "record", str(bag), "--json"], domain, tmp_path / "r.log")

        # Every topic but the command: three frequencies, two Imu, temperature, applied rate,
        # diagnostics (1 Hz, the last to come).
        def every_topic() -> bool:
            prog = rec.progress()
            return prog is not None and prog[2] >= 8 and prog[0] >= 1500

        rec.wait_for(every_topic, "8 topics and 1500 messages recorded")
        code, out = rec.stop(signal.SIGINT)
    finally:
        ex.shutdown(timeout_sec=1.0)
        probe.destroy_node()
        ctx.try_shutdown()
        for p in procs:
            p.stop()
    assert code == 0, rec.lines[-5:]
    result = json.loads(out)
    axes = [axis_frequencies_topic(a) for a in "xyz"]
    assert set(result["messages"]) >= {*axes, "/imu/data_raw", "/rate_estimate"}
    assert result["missing_topics"] == ["/spin_rate_cmd"]
    with BagReader(bag) as reader:
        config = GyroConfig.from_custom_data(reader.read_custom_data())
        raw = reader.read_messages()
    assert config.three_axes and config.device_spread == 0.002 and config.seed == 11
    period = period_ns(config.publish_rate)
    unit = make_unit(config)
    recorded = {t: decode_vector3_stamped(raw[t].payloads) for t in axes}
    first = recorded[axes[0]]
    span = 40_000
    rates = config.profile(np.arange(span) * period / NS_PER_S)
    ms = unit.simulate(np.column_stack([rates, rates, rates]))
    k0 = int(np.flatnonzero(ms[0].lower_hz == first.xyz[0, 0])[0])
    t0 = int(first.stamp_ns[0]) - k0 * period
    for m, t in zip(ms, axes, strict=True):
        f = recorded[t]
        k = (f.stamp_ns - t0) // period
        np.testing.assert_array_equal(m.lower_hz[k], f.xyz[:, 0])
        np.testing.assert_array_equal(m.whirl[k], f.xyz[:, 2])
    # rate_estimator (same axes, seed, spread) published what gyro_sim did, per stamp.
    own = decode_imu(raw["/imu/data_raw"].payloads)
    est = decode_imu(raw["/rate_estimate"].payloads)
    by_stamp = {int(s): i for i, s in enumerate(own.stamp_ns)}
    both = [(by_stamp[int(s)], j) for j, s in enumerate(est.stamp_ns) if int(s) in by_stamp]
    assert len(both) > 100
    i, j = np.array(both).T
    np.testing.assert_array_equal(own.angular_velocity_rad_s[i], est.angular_velocity_rad_s[j])


def test_play_of_a_three_axis_bag_into_live_rate_estimators(tmp_path: Path) -> None:
    """A `cberb simulate` bag of the xyz unit (spread devices, drawn misalignment) played
    back: the player publishes the three frequency topics and declares the unit's
    parameters; rate_estimator started as replay.launch.py starts it (the bag's axis, seed,
    device_spread and device) gives the recorded imu/data_raw bit for bit on every axis; one
    with the axis alone reports the mismatch with the arguments that fix it."""
    from _rosutil import Probe, diag_values, ros_args, stamp_ns
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    from cberb_ros.interfaces import ESTIMATOR_STATUS_SUFFIX, axis_frequencies_topic, status_name
    from cberb_ros.launching import estimator_parameters_of_bag

    domain = _domain(4)
    bag = tmp_path / "xyz"
    made = Proc(
        [
            _script("cberb"),
            *("simulate", "--profile", "sine", "--amplitude", "2", "--period", "1"),
            *("--duration", "2", "--rate", "200", "--sensitive-axis", "xyz"),
            *("--device-spread", "0.002", "--misalignment-std", "0.001", "--seed", "11"),
            *("--output", str(bag), "--quiet"),
        ],
        domain,
        tmp_path / "simulate.log",
    )
    assert made.popen.wait(timeout=60) == 0, made.tail()
    with BagReader(bag) as reader:
        custom = reader.read_custom_data()
        raw = decode_imu(reader.read_messages(["/imu/data_raw"])["/imu/data_raw"].payloads)
    config = GyroConfig.from_custom_data(custom)
    assert config.three_axes and config.misalignment_std_rad == 0.001
    rates = raw.angular_velocity_rad_s.tolist()
    expected = {int(s): tuple(w) for s, w in zip(raw.stamp_ns, rates, strict=True)}
    assert np.all(np.ptp(raw.angular_velocity_rad_s, axis=0) > 1.0), "every axis turns"
    axes = [axis_frequencies_topic(a) for a in "xyz"]
    # The first as replay.launch.py starts it: on /clock, with the bag's read-only settings.
    launched = {
        "use_sim_time": True,
        "simulator_node": "/cberb_player",
        **estimator_parameters_of_bag(custom),
    }
    assert launched["seed"] == 11 and launched["device_spread"] == 0.002
    # The second with only the axis: without the unit's draw, which it cannot follow.
    unmatched_args = [
        *("--ros-args", "-p", "simulator_node:=/cberb_player", "-p", "sensitive_axis:=xyz"),
        *("-r", "__node:=unmatched", "-r", "rate_estimate:=/unmatched/rate_estimate"),
    ]
    estimators = [
        Proc([_script("rate_estimator"), *ros_args(launched)], domain, tmp_path / "est.log"),
        Proc([_script("rate_estimator"), *unmatched_args], domain, tmp_path / "unmatched.log"),
    ]
    probe = Probe(domain, "bag_play_xyz_probe")
    exact: list[int] = []
    unmatched: list[Imu] = []
    heard = dict.fromkeys(axes, 0)
    diag: dict[str, dict[str, str]] = {}

    def same(msg: Imu) -> bool:
        w = msg.angular_velocity
        return expected.get(stamp_ns(msg)) == (w.x, w.y, w.z)

    def on_estimate(msg: Imu) -> None:
        if same(msg):
            exact.append(stamp_ns(msg))

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for s in msg.status:
            diag[s.name] = diag_values(s)

    def counter(topic: str) -> Callable[[Vector3Stamped], None]:
        def count(_: Vector3Stamped) -> None:
            heard[topic] += 1

        return count

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    probe.node.create_subscription(Imu, "/rate_estimate", on_estimate, qos)
    probe.node.create_subscription(Imu, "/unmatched/rate_estimate", unmatched.append, qos)
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    for t in axes:
        probe.node.create_subscription(Vector3Stamped, t, counter(t), qos)
    good = status_name("/rate_estimator", ESTIMATOR_STATUS_SUFFIX)
    bad = status_name("/unmatched", ESTIMATOR_STATUS_SUFFIX)
    player = Proc(
        [_script("cberb"), "play", str(bag), "--topics", *axes, "--loop", "--json"],
        domain,
        tmp_path / "play.log",
    )
    try:

        def done() -> bool:
            assert player.alive(), player.tail()
            return (
                len(exact) >= 200
                and min(heard.values()) >= 200
                and diag.get(good, {}).get("synced_with_simulator") == "true"
                and diag.get(bad, {}).get("synced_with_simulator") == "true"
            )

        ok = probe.spin_until(done, DEADLINE_S)
        assert ok, (
            f"{len(exact)} estimates equal to imu/data_raw, frequencies heard {heard}, "
            f"diagnostics {sorted(diag)}; player: {player.tail(3)}; "
            f"rate_estimator: {estimators[0].tail(3)}"
        )
        # The player declares the unit's parameters, the bag's values.
        client = probe.client(GetParameters, "/cberb_player/get_parameters")
        names = ["sensitive_axis", "device_spread", "seed", "misalignment_std_rad"]
        names += ["misalignment_rad", "vdc_drive", "mode_match"]
        answer = probe.call(client, GetParameters.Request(names=names))
        values = answer.values
        declared = {n: parameter_value_to_python(v) for n, v in zip(names, values, strict=True)}
    finally:
        code, out = player.stop(signal.SIGINT)
        for p in estimators:
            p.stop()
        probe.close()
    bag_params = config.parameters()
    assert declared == {n: bag_params[n] for n in names} | {
        "misalignment_rad": list(bag_params["misalignment_rad"])
    }
    assert diag[good]["simulator_mismatch"] == "none", diag[good]
    assert diag[good]["sensitive_axis"] == "xyz"
    assert diag[bad]["simulator_mismatch"] == "device_spread,seed", diag[bad]
    fix = "start it with --ros-args -p device_spread:=0.002 -p seed:=11"
    assert any(fix in line for line in estimators[1].lines), estimators[1].tail()
    assert not any(same(m) for m in unmatched), "other devices, other rates"
    assert code == 0, player.lines[-5:]
    result = json.loads(out)
    assert result["parameters_declared"] and result["stopped_by"] == "SIGINT"
    assert all(result["published"][t] >= 200 for t in axes), result["published"]
