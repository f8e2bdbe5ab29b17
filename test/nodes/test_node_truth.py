"""gyro_sim driven by truth (``input`` imu or odometry): real nodes, real messages, over DDS.

Each test builds a private context on this run's ROS domain and puts its nodes in a fresh
namespace (and a private /clock), as test_node_inprocess.py does.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.nodes.errors import StartupError  # noqa: E402
from cberb_ros.nodes.gyro_sim import GyroSimNode  # noqa: E402
from cberb_ros.sensor.measurement import FmGyroSimulator  # noqa: E402
from cberb_ros.sensor.noise import NoiseSettings  # noqa: E402
from cberb_ros.sensor.operating import max_rate_rad_s  # noqa: E402

pytestmark = pytest.mark.ros

NS = 1_000_000_000
_env = os.environ.get("ROS_DOMAIN_ID", "").strip()
DOMAIN = int(_env) if _env else 101 + os.getpid() % 100
_serial = itertools.count()
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * NS + int(msg.header.stamp.nanosec)


class Ros:
    """Private context, one executor, a probe node and the gyro_sim under test."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.ns = f"/cberb_truth_{os.getpid()}_{next(_serial)}"
        self.nodes: list[Node] = []
        self.probe = self.add(Node("probe", namespace=self.ns, context=self.context))
        self._repeat: list[tuple[Any, Any]] = []
        self.probe.create_timer(0.05, self._republish)

    def add(self, node: Node) -> Any:
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def gyro_sim(self, **params: Any) -> GyroSimNode:
        return self.add(
            GyroSimNode(
                context=self.context,
                namespace=self.ns,
                parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
                cli_args=["--ros-args", "-r", f"/clock:={self.ns}/clock"],
            )
        )

    def collect(self, msg_type: Any, topic: str, qos: Any = RELIABLE) -> list[Any]:
        out: list[Any] = []
        self.probe.create_subscription(msg_type, topic, out.append, qos)
        return out

    def keep_publishing(self, pub: Any, msg: Any | None) -> None:
        """Publish ``msg`` on ``pub`` now and every 50 ms (None: stop)."""
        self._repeat = [] if msg is None else [(pub, msg)]
        self._republish()

    def _republish(self) -> None:
        for pub, msg in self._repeat:
            pub.publish(msg)

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def ros() -> Iterator[Ros]:
    r = Ros()
    try:
        yield r
    finally:
        r.close()


def _status(msgs: list[DiagnosticArray], ns: str) -> DiagnosticStatus | None:
    """The latest status of the gyro_sim in namespace ``ns``."""
    for m in reversed(msgs):
        for s in m.status:
            if s.name.startswith(f"{ns}/gyro_sim:"):
                return s
    return None


def _values(s: DiagnosticStatus | None) -> dict[str, str]:
    return {} if s is None else {kv.key: kv.value for kv in s.values}


def _imu(wx: float, wy: float, wz: float, accel: tuple[float, float, float]) -> Imu:
    m = Imu()
    m.header.frame_id = "robot/imu_sensor"
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = wx, wy, wz
    a = m.linear_acceleration
    a.x, a.y, a.z = accel
    return m


def test_imu_truth_on_simulated_time_within_one_period(ros: Ros) -> None:
    """use_sim_time with a /clock publisher: each truth message shows in the first sample
    after it (stamp within one period of its arrival on the node clock), spin_rate_applied
    carries it on the sample's stamp, and a silent truth topic turns the diagnostics WARN
    while the output keeps the last truth."""
    period = 5_000_000
    sim = ros.gyro_sim(
        use_sim_time=True,
        noise=False,
        input="imu",
        publish_rate=200.0,
        sensitive_axis="z",
        truth_timeout_s=0.5,
    )
    imu = ros.collect(Imu, "imu/data_raw")
    applied = ros.collect(Vector3Stamped, "spin_rate_applied")
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    clock = ros.probe.create_publisher(Clock, "clock", 10)
    truth = ros.probe.create_publisher(Imu, "truth/imu", 10)  # reliable, as ros_gz_bridge's
    now = [NS]

    def advance(t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, NS)
        clock.publish(msg)
        now[0] = t_ns
        # Every sample due by t_ns (the grid starts at the first tick) is published.
        ok = ros.spin_until(
            lambda: (
                bool(freq) and _stamp_ns(freq[-1]) > t_ns - period and len(applied) == len(freq)
            ),
            5.0,
        )
        assert ok, f"no sample due by simulated t={t_ns / NS:.4f} s"

    for k in range(40):
        advance(NS + k * period)
    assert all(m.vector.z == 0.0 for m in applied)  # no profile, no truth yet: at rest

    # gyro_sim takes the truth at its sample ticks, so a message is only "arrived" once DDS
    # has delivered it: the probe's own reader of the topic, in the same participant, shows
    # that. The clock stays stopped meanwhile, so no tick can take it early.
    delivered = ros.collect(Imu, "truth/imu")

    def send(msg: Imu) -> int:
        """Publish with the clock stopped until it is delivered; its arrival (node clock)."""
        before = len(delivered)
        taken = sim.truth_messages
        truth.publish(msg)
        assert ros.spin_until(lambda: len(delivered) > before, 5.0)
        assert sim.truth_messages == taken  # no tick ran: the sample grid decides
        return sim.get_clock().now().nanoseconds

    # Off the sample grid: 1.2 s + 2.3 ms, stepped by 1 ms.
    t = NS + 40 * period + 2_300_000
    delays = []
    for value in (1.25, -0.5, 3.0):
        advance(t)
        arrived = send(_imu(7.0, -7.0, value, (0.1, 0.2, 9.81)))
        assert arrived == t
        n0 = len(applied)
        while len(applied) == n0 or applied[-1].vector.z != value:
            t += 1_000_000
            advance(t)
            assert t - arrived < 10 * period, "truth not reflected"
        first = next(m for m in applied[n0:] if m.vector.z == value)
        delays.append(_stamp_ns(first) - arrived)
        t += 3 * period
        advance(t)
    print(f"truth arrival to first sample reflecting it: {[d / 1e6 for d in delays]} ms")
    assert all(0 < d <= period for d in delays), delays
    # The acceleration of the latest truth is held for the sensor model.
    assert sim.truth_acceleration_m_s2 == (0.1, 0.2, 9.81)
    # spin_rate_applied: the sensitive (z) component, 0 on x and y, on every sample's stamp.
    assert [_stamp_ns(m) for m in applied] == [_stamp_ns(m) for m in freq]
    assert all(m.vector.x == 0.0 and m.vector.y == 0.0 for m in applied)
    assert all(m.header.frame_id == "imu_link" for m in applied)
    # imu/data_raw: the ideal sensor at the applied rate under the truth's acceleration, as
    # the sensor model gives it for that rate and specific force (0.1 and 0.2 m/s^2 across
    # the beam move the estimate by 1e-4 rad/s and more: the acceleration reaches the model).
    model = FmGyroSimulator(sim.op, NoiseSettings(enabled=False), sensitive_axis="z")
    expected = {0.0: model.step(0.0).rate_estimate_rad_s}
    for value in (1.25, -0.5, 3.0):
        expected[value] = model.step(value, (0.1, 0.2, 9.81)).rate_estimate_rad_s
        assert abs(expected[value] - value) > 1e-4
    by_stamp = {_stamp_ns(m): m.vector.z for m in applied}
    assert ros.spin_until(lambda: len(imu) == len(freq), 2.0)
    for m in imu:
        want = expected[by_stamp[_stamp_ns(m)]]
        assert m.angular_velocity.z == pytest.approx(want, rel=1e-12, abs=1e-12)

    # 2 s of simulated time with no truth: WARN, and the output holds 3 rad/s.
    end = t + 2 * NS
    while t < end:
        t += 50_000_000
        advance(t)

    def silent() -> bool:
        s = _status(diag, ros.ns)
        return s is not None and s.level == DiagnosticStatus.WARN and "no truth/imu" in s.message

    assert ros.spin_until(silent, 5.0), _status(diag, ros.ns)
    values = _values(_status(diag, ros.ns))
    assert values["input"] == "imu" and values["rate_source"] == "truth/imu"
    assert float(values["truth_age_s"]) > 0.5 and int(values["truth_messages"]) >= 3
    assert all(m.vector.z == 3.0 for m in applied[-100:])
    assert imu[-1].angular_velocity.z == pytest.approx(expected[3.0], rel=1e-12)


def test_odometry_truth_in_the_child_frame_bad_truth_dropped_and_clamped(ros: Ros) -> None:
    """twist.twist.angular drives the sensitive axis; a non-finite message is dropped and
    counted; beyond the stable range spin_rate_applied carries the clamped rate."""
    sim = ros.gyro_sim(noise=False, input="odometry", sensitive_axis="y", truth_timeout_s=0.3)
    imu = ros.collect(Imu, "imu/data_raw")
    applied = ros.collect(Vector3Stamped, "spin_rate_applied", qos_profile_sensor_data)
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    pub = ros.probe.create_publisher(Odometry, "truth/odom", qos_profile_sensor_data)
    odom = Odometry()
    odom.header.frame_id = "odom"
    odom.child_frame_id = "base_link"
    odom.twist.twist.angular.x, odom.twist.twist.angular.y = 0.3, 1.5
    odom.twist.twist.linear.y = 7.0  # not a rate: must not show
    odom.pose.pose.orientation.w = 1.0
    ros.keep_publishing(pub, odom)

    def settled(value: float) -> bool:
        return len(applied) > 5 and all(m.vector.y == value for m in applied[-5:])

    assert ros.spin_until(lambda: settled(1.5))
    assert ros.spin_until(lambda: imu[-1].angular_velocity.y == pytest.approx(1.5, rel=1e-6))
    assert sim.truth_acceleration_m_s2 is None  # odometry carries no acceleration
    i0 = len(applied)
    # gyro_sim takes the latest message at each tick (keep-last 1): the good one stops, so
    # that no bad message is overwritten before a tick takes it.
    ros.keep_publishing(pub, None)
    for bad in (math.nan, math.inf, -math.inf):
        b = Odometry()
        b.twist.twist.angular.y = bad
        pub.publish(b)
        ros.spin_for(0.02)
    b = Odometry()
    b.twist.twist.angular.y, b.twist.twist.angular.z = 2.0, math.nan  # unmeasured axis: dropped
    pub.publish(b)
    ros.spin_for(0.2)
    assert all(m.vector.y == 1.5 for m in applied[i0:])
    assert all(math.isfinite(m.angular_velocity.y) for m in imu)

    def dropped() -> bool:
        return int(_values(_status(diag, ros.ns)).get("dropped_truth_total", "0")) >= 4

    assert ros.spin_until(dropped, 5.0)
    s = _status(diag, ros.ns)
    assert s is not None and s.level >= DiagnosticStatus.WARN

    odom.twist.twist.angular.y = -1e6
    ros.keep_publishing(pub, odom)
    top = max_rate_rad_s(sim.op)
    assert ros.spin_until(lambda: settled(-top))
    assert all(m.vector.x == 0.0 and m.vector.z == 0.0 for m in applied)

    # Silence: WARN within the diagnostics period after the 0.3 s timeout; output held.
    ros.keep_publishing(pub, None)

    def silent() -> bool:
        s = _status(diag, ros.ns)
        return s is not None and "no truth/odom" in s.message

    assert ros.spin_until(silent, 5.0)
    assert _status(diag, ros.ns).level >= DiagnosticStatus.WARN  # type: ignore[union-attr]
    assert settled(-top)


def test_input_is_read_only_checked_and_the_profile_drives_until_truth(ros: Ros) -> None:
    with pytest.raises(StartupError, match="allowed: command, imu, odometry"):
        ros.gyro_sim(input="gazebo")
    with pytest.raises(StartupError, match="truth_timeout_s"):
        ros.gyro_sim(truth_timeout_s=0.0)
    sim = ros.gyro_sim(
        noise=False, input="imu", profile="constant", profile_amplitude=2.0, truth_timeout_s=0.2
    )
    imu = ros.collect(Imu, "imu/data_raw")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    assert ros.spin_until(
        lambda: len(imu) > 5 and imu[-1].angular_velocity.x == pytest.approx(2.0, rel=1e-6)
    )
    assert ros.spin_until(
        lambda: _values(_status(diag, ros.ns)).get("rate_source") == "profile constant"
    )
    # No truth yet: the silence counts from the first sample; the profile drives meanwhile.
    assert ros.spin_until(
        lambda: (
            "no truth/imu for" in getattr(_status(diag, ros.ns), "message", "")
            and "none received yet; profile constant drives" in _status(diag, ros.ns).message
        )  # type: ignore[union-attr]
    )
    assert _values(_status(diag, ros.ns))["truth_age_s"] == "nan"
    # No command input: a spin_rate_cmd is not listened to.
    cmd = ros.probe.create_publisher(Vector3Stamped, "spin_rate_cmd", 10)
    c = Vector3Stamped()
    c.vector.x = -4.0
    ros.keep_publishing(cmd, c)
    ros.spin_for(0.3)
    assert imu[-1].angular_velocity.x == pytest.approx(2.0, rel=1e-6)
    # The first truth takes over from the profile. Its acceleration is marked "not
    # provided" (REP 145: covariance[0] = -1), so the model sees none.
    pub = ros.probe.create_publisher(Imu, "truth/imu", qos_profile_sensor_data)
    no_accel = _imu(0.5, 0.0, 0.0, (0.0, 0.0, 9.81))
    no_accel.linear_acceleration_covariance[0] = -1.0
    ros.keep_publishing(pub, no_accel)
    assert ros.spin_until(lambda: imu[-1].angular_velocity.x == pytest.approx(0.5, rel=1e-9))
    assert sim.truth_acceleration_m_s2 is None
    # Truth every 50 ms, within the 0.2 s timeout: the warning clears.
    n = len(diag)
    assert ros.spin_until(
        lambda: len(diag) > n + 1 and _status(diag, ros.ns).level == DiagnosticStatus.OK  # type: ignore[union-attr]
    ), _status(diag, ros.ns)
    # `input` is read-only: a live change is refused with the reason, the node keeps going.
    client = ros.probe.create_client(SetParameters, f"{ros.ns}/gyro_sim/set_parameters")
    assert ros.spin_until(client.service_is_ready)
    req = SetParameters.Request(
        parameters=[Parameter("input", value="odometry").to_parameter_msg()]
    )
    future = client.call_async(req)
    assert ros.spin_until(future.done)
    (r,) = future.result().results
    assert not r.successful and "read-only" in r.reason and "input" in r.reason
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 5)
    # Given, 1 g across an x-axis gyro's beam shifts its reading: the model's, sample by sample.
    ros.keep_publishing(pub, _imu(0.5, 0.0, 0.0, (0.0, 0.0, 9.81)))
    model = FmGyroSimulator(sim.op, NoiseSettings(enabled=False), sensitive_axis="x")
    want = model.step(0.5, (0.0, 0.0, 9.81)).rate_estimate_rad_s
    assert abs(want - 0.5) > 0.1
    assert ros.spin_until(lambda: imu[-1].angular_velocity.x == pytest.approx(want, rel=1e-12))
    assert sim.truth_acceleration_m_s2 == (0.0, 0.0, 9.81)


def test_use_sim_time_switched_live_moves_the_stamps_to_the_clock_topic(ros: Ros) -> None:
    """The tick reads the system clock directly only while simulated time is off: switching
    ``use_sim_time`` at run time moves the samples onto /clock and back."""
    sim = ros.gyro_sim(noise=False, publish_rate=200.0)
    imu = ros.collect(Imu, "imu/data_raw")
    clock = ros.probe.create_publisher(Clock, "clock", 10)
    assert ros.spin_until(lambda: len(imu) >= 5)
    assert abs(_stamp_ns(imu[-1]) - time.time_ns()) < 2 * NS  # the system clock
    assert sim.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
    n = len(imu)
    t = [42 * NS]

    def on_sim_clock() -> bool:
        """Step the simulated clock a period whenever the samples have caught up with it."""
        near = len(imu) > n and abs(_stamp_ns(imu[-1]) - t[0]) <= 10_000_000
        if near and t[0] >= 43 * NS:
            return True
        if near or len(imu) == n:
            t[0] += 5_000_000
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t[0], NS)
        clock.publish(msg)
        return False

    assert ros.spin_until(on_sim_clock, 20.0), "samples not on the simulated clock"
    stamps = [_stamp_ns(m) for m in imu[n:]]
    assert all(s < 44 * NS for s in stamps[1:]) and len(stamps) > 100
    assert sim.set_parameters([Parameter("use_sim_time", value=False)])[0].successful
    assert ros.spin_until(lambda: abs(_stamp_ns(imu[-1]) - time.time_ns()) < 2 * NS, 5.0)
