"""gyro_sim and rate_estimator as real rclpy nodes in a private context, over DDS.

Each test builds its own context on this run's ROS domain and puts its nodes in a fresh
namespace, so tests never hear one another (or a concurrent run) even on a shared domain.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from _rosutil import Probe, latest_status  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.model import coupled_frequencies, mode_matched_point, split_slope_hz_per_rad_s  # noqa: E402
from cberb_ros.nodes.errors import StartupError  # noqa: E402
from cberb_ros.nodes.gyro_sim import GyroSimNode  # noqa: E402
from cberb_ros.nodes.rate_estimator import RateEstimatorNode  # noqa: E402

pytestmark = pytest.mark.ros


def _domain() -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "")
    # Outside `make test`: a domain from the PID, above the Makefile's 1..100.
    return int(env) if env.strip() else 101 + os.getpid() % 100


DOMAIN = _domain()
_serial = itertools.count()
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


class Ros(Probe):
    """The probe's harness in a fresh namespace, and the nodes under test."""

    def __init__(self) -> None:
        super().__init__(DOMAIN, namespace=f"/cberb_test_{os.getpid()}_{next(_serial)}")
        self.probe = self.node
        self._cmd_pub = self.node.create_publisher(Vector3Stamped, "spin_rate_cmd", 10)

    def _kwargs(self, params: dict[str, Any]) -> dict[str, Any]:
        return self.node_kwargs(params)

    def gyro_sim(self, **params: Any) -> GyroSimNode:
        return self.add(GyroSimNode(**self.node_kwargs(params)))

    def rate_estimator(self, **params: Any) -> RateEstimatorNode:
        params.setdefault("simulator_node", f"{self.ns}/gyro_sim")
        return self.add(RateEstimatorNode(**self.node_kwargs(params)))

    def command(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        """Publish this command now and every 50 ms from now on."""
        msg = Vector3Stamped()
        msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
        self.keep_publishing(self._cmd_pub, msg)

    def set_node_params(self, node: str, **params: Any) -> list[SetParametersResult]:
        req = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in params.items()]
        )
        return list(self.call_once(SetParameters, f"{node}/set_parameters", req).results)

    def set_params_atomically(self, node: str, **params: Any) -> SetParametersResult:
        req = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in params.items()]
        )
        return self.call_once(
            SetParametersAtomically, f"{node}/set_parameters_atomically", req
        ).result

    def get_params(self, node: str, *names: str) -> list[Any]:
        req = GetParameters.Request(names=list(names))
        values = self.call_once(GetParameters, f"{node}/get_parameters", req).values
        return [
            Parameter.from_parameter_msg(_msg(n, v)).value
            for n, v in zip(names, values, strict=True)
        ]


def _msg(name: str, value: Any) -> Any:
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value)


@pytest.fixture
def ros() -> Iterator[Ros]:
    r = Ros()
    try:
        yield r
    finally:
        r.close()


def _status(msgs: list[DiagnosticArray], name: str) -> DiagnosticStatus | None:
    return latest_status(msgs, name)


def _settled(msgs: list[Any], value: float, rtol: float, n: int = 5) -> bool:
    """The last n messages all carry ``value`` on x within rtol."""
    tail = msgs[-n:]
    return len(tail) == n and all(
        abs(m.angular_velocity.x - value) <= rtol * abs(value) for m in tail
    )


# ---------------------------------------------------------------------------------------------
def test_matched_noise_free_round_trip(ros: Ros) -> None:
    ros.gyro_sim(noise=False, publish_rate=200.0)
    ros.rate_estimator()
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    ros.command(x=2.0)
    assert ros.spin_until(lambda: _settled(imu, 2.0, 0.01) and _settled(est, 2.0, 0.01))
    i0, e0, f0 = len(imu), len(est), len(freq)
    ros.spin_for(0.3)
    for m in imu[i0:] + est[e0:]:
        assert m.angular_velocity.x == pytest.approx(2.0, rel=0.01)
    split = [m.vector.y - m.vector.x for m in freq[f0:]]
    assert np.allclose(np.array(split) / 2.0, 0.313, atol=0.002)
    assert all(m.vector.z == 1.0 for m in freq[f0:])
    # rate_estimate carries the stamp of the frequencies it came from.
    freq_stamps = {_stamp_ns(m) for m in freq}
    assert all(_stamp_ns(m) in freq_stamps for m in est[e0:])

    # REP 145 conventions: orientation and acceleration not provided, unmeasured axes huge.
    m = imu[-1]
    assert m.header.frame_id == "imu_link"
    assert m.orientation_covariance[0] == -1.0 and m.linear_acceleration_covariance[0] == -1.0
    assert m.angular_velocity.y == 0.0 and m.angular_velocity.z == 0.0
    assert m.angular_velocity_covariance[4] >= 1e6 and m.angular_velocity_covariance[8] >= 1e6
    assert 0.0 < m.angular_velocity_covariance[0] < 1e-6

    ros.command(x=-2.0)
    assert ros.spin_until(lambda: _settled(imu, -2.0, 0.01) and _settled(est, -2.0, 0.01))
    assert freq[-1].vector.z == -1.0


def test_noise_std_matches_published_covariance(ros: Ros) -> None:
    """10 s of simulated time, driven through /clock (use_sim_time), at 200 Hz."""
    white = 1e-3
    ros.gyro_sim(
        use_sim_time=True,
        noise=True,
        white_noise_hz_per_sqrt_hz=white,
        tracker_bandwidth_hz=50.0,
        profile="constant",
        profile_amplitude=2.0,
        publish_rate=200.0,
        seed=5,
    )
    ros.rate_estimator(white_noise_hz_per_sqrt_hz=white)
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    clock = ros.probe.create_publisher(Clock, "clock", 10)
    t_ns = 1_000_000_000
    end_ns = 12_000_000_000
    while t_ns <= end_ns:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock.publish(msg)
        target = t_ns - 10_000_000
        ok = ros.spin_until(lambda t=target: bool(imu) and _stamp_ns(imu[-1]) >= t, 3.0)
        assert ok, f"no sample at simulated t={t_ns / 1e9:.2f} s"
        t_ns += 50_000_000
    ros.spin_until(lambda: len(est) >= len(imu), 2.0)

    def window(msgs: list[Imu]) -> list[Imu]:
        return [m for m in msgs if 1.5e9 <= _stamp_ns(m) < 11.5e9]

    wi, we = window(imu), window(est)
    assert len(wi) >= 1990 and len(we) >= 1990  # 10 s at 200 Hz, no gaps
    for msgs in (wi, we):
        assert (np.diff([_stamp_ns(m) for m in msgs]) == 5_000_000).all()
    std_i = float(np.std([m.angular_velocity.x for m in wi]))
    std_e = float(np.std([m.angular_velocity.x for m in we]))
    cov_i = float(np.mean([m.angular_velocity_covariance[0] for m in wi]))
    cov_e = float(np.mean([m.angular_velocity_covariance[0] for m in we]))
    op = mode_matched_point(vdc_sense=5.0)
    sigma_f = white * math.sqrt(math.pi * 50.0 / 2.0)
    predicted = math.sqrt(2.0) * sigma_f / float(split_slope_hz_per_rad_s(op, 2.0))
    print(
        f"std imu {std_i:.5g} est {std_e:.5g}; published {math.sqrt(cov_i):.5g} "
        f"{math.sqrt(cov_e):.5g}; predicted {predicted:.5g} rad/s"
    )
    assert std_i == pytest.approx(math.sqrt(cov_i), rel=0.2)
    assert std_e == pytest.approx(math.sqrt(cov_e), rel=0.2)
    assert math.sqrt(cov_i) == pytest.approx(predicted, rel=0.2)
    assert np.mean([m.angular_velocity.x for m in wi]) == pytest.approx(2.0, abs=0.01)


def test_pull_in_bias_refused_through_service(ros: Ros) -> None:
    ros.gyro_sim(noise=False)
    imu = ros.collect(Imu, "imu/data_raw")
    node = f"{ros.ns}/gyro_sim"
    assert ros.spin_until(lambda: len(imu) > 0)
    for name, value, words in (
        ("vdc_sense", 40.0, "pull-in"),
        ("vdc_sense", 34.31, "pull-in"),
        ("vdc_sense", math.nan, "not finite"),
        ("vdc_sense", -1.0, "negative"),
        ("vdc_sense", "high", "type"),
    ):
        (result,) = ros.set_node_params(node, **{name: value})
        assert not result.successful, (name, value)
        assert words in result.reason, result.reason
    r = ros.set_params_atomically(node, mode_match=False, vdc_drive=35.0)
    assert not r.successful and "pull-in" in r.reason
    # Under mode_match, vdc_drive alone would be ignored: refused, with the reason.
    (r,) = ros.set_node_params(node, vdc_drive=3.0)
    assert not r.successful and "mode_match" in r.reason
    # Read-only device override.
    (r,) = ros.set_node_params(node, youngs_modulus=169e9)
    assert not r.successful and "read-only" in r.reason
    assert ros.get_params(node, "vdc_sense", "vdc_drive", "youngs_modulus") == [5.0, 10.0, 160e9]
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 20), "node stopped publishing"


def test_integer_and_double_values(ros: Ros) -> None:
    ros.gyro_sim(noise=False, publish_rate=400, vdc_sense=6, youngs_modulus=169_000_000_000)
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    node = f"{ros.ns}/gyro_sim"
    assert ros.spin_until(lambda: len(freq) > 5)
    assert ros.get_params(node, "publish_rate", "vdc_sense") == [400, 6]

    def spacing() -> int:
        # Samples published before the change may still be in flight: look at the latest.
        n = len(freq)
        ros.spin_until(lambda: len(freq) > n + 20)
        return int(np.median(np.diff([_stamp_ns(m) for m in freq[-10:]])))

    assert spacing() == 2_500_000
    for value, period in ((100, 10_000_000), (250.0, 4_000_000)):
        (r,) = ros.set_node_params(node, publish_rate=value)
        assert r.successful, r.reason
        assert spacing() == period
    (r,) = ros.set_node_params(node, vdc_sense=7)
    assert r.successful, r.reason
    (r,) = ros.set_node_params(node, vdc_sense=7.5)
    assert r.successful, r.reason
    (r,) = ros.set_node_params(node, publish_rate=0)
    assert not r.successful and "publish_rate" in r.reason


def test_startup_refusal_raises(ros: Ros) -> None:
    with pytest.raises(StartupError, match="pull-in"):
        GyroSimNode(**ros._kwargs({"vdc_sense": 40.0}))
    # Stored for later under mode_match (see test_dumped_parameter_set_restarts), but the
    # value itself is still judged: beyond pull-in is refused even while unused.
    with pytest.raises(StartupError, match="pull-in"):
        RateEstimatorNode(**ros._kwargs({"vdc_drive": 40.0}))
    # A soft device lowers pull-in: the bias is judged against the overridden device.
    with pytest.raises(StartupError, match="pull-in"):
        GyroSimNode(**ros._kwargs({"youngs_modulus": 1e9}))
    ros.gyro_sim(youngs_modulus=1e9, vdc_sense=1.0)


def test_nan_command_dropped_and_clamped_command_flagged(ros: Ros) -> None:
    ros.gyro_sim(noise=False)
    ros.rate_estimator()
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    name = f"{ros.ns}/gyro_sim:"
    ros.command(x=2.0)
    assert ros.spin_until(lambda: _settled(imu, 2.0, 0.01) and _settled(est, 2.0, 0.01))
    i0 = len(imu)
    for bad in (math.nan, math.inf, -math.inf):
        ros.command(x=bad)
        ros.spin_for(0.15)
    # NaN on an unmeasured axis is not the sensor's business.
    ros.command(x=2.0, y=math.nan)
    ros.spin_for(0.15)
    assert all(m.angular_velocity.x == pytest.approx(2.0, rel=0.01) for m in imu[i0:])

    def dropped() -> bool:
        s = _status(diag, name)
        return (
            s is not None
            and int(dict((k.key, k.value) for k in s.values)["dropped_commands_total"]) >= 3
        )

    assert ros.spin_until(dropped, 5.0)

    ros.command(x=1e6)

    def clamped() -> bool:
        s = _status(diag, name)
        return s is not None and s.level == DiagnosticStatus.ERROR and "clamped" in s.message

    assert ros.spin_until(clamped, 5.0)
    for m in imu[-20:] + est[-20:]:
        assert math.isfinite(m.angular_velocity.x) and 9e4 < m.angular_velocity.x < 9.5e4
    assert all(math.isfinite(m.vector.x) and math.isfinite(m.vector.y) for m in freq[-20:])


@pytest.mark.parametrize("topic", ["imu/data_raw", "modal_frequencies", "rate_estimate"])
def test_sensor_data_and_reliable_subscribers_both_receive(ros: Ros, topic: str) -> None:
    ros.gyro_sim(noise=False)
    ros.rate_estimator()
    msg_type = Vector3Stamped if topic == "modal_frequencies" else Imu
    best_effort = ros.collect(msg_type, topic, qos_profile_sensor_data)
    reliable = ros.collect(msg_type, topic, 10)
    assert ros.spin_until(lambda: len(best_effort) >= 10 and len(reliable) >= 10)


def test_estimator_follows_simulator(ros: Ros) -> None:
    # Started apart on purpose: the estimator must take the simulator's values on its own.
    ros.gyro_sim(noise=False, vdc_sense=8.0)
    estimator = ros.rate_estimator()
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    ros.command(x=2.0)
    assert ros.spin_until(lambda: estimator.get_parameter("vdc_sense").value == 8.0)
    assert ros.spin_until(lambda: _settled(imu, 2.0, 0.01) and _settled(est, 2.0, 0.01))

    # A live change through the service, followed via /parameter_events.
    node = f"{ros.ns}/gyro_sim"
    f0 = len(freq)
    (r,) = ros.set_node_params(node, vdc_sense=3)
    assert r.successful, r.reason
    assert ros.spin_until(lambda: estimator.get_parameter("vdc_sense").value == 3)
    e0 = len(est)
    assert ros.spin_until(lambda: len(est) > e0 + 10)
    assert all(m.angular_velocity.x == pytest.approx(2.0, rel=0.01) for m in est[e0:])
    stamps = np.diff([_stamp_ns(m) for m in freq[f0:]])
    assert (stamps == 5_000_000).all(), "gap in modal_frequencies across the bias change"

    # The paper's unbiased point: mismatched, near-zero sensitivity, reported as such.
    r = ros.set_params_atomically(node, mode_match=False, vdc_drive=0.0, vdc_sense=0.0)
    assert r.successful, r.reason
    assert ros.spin_until(
        lambda: (
            estimator.get_parameter("mode_match").value is False
            and estimator.get_parameter("vdc_drive").value == 0.0
            and estimator.get_parameter("vdc_sense").value == 0.0
        )
    )
    e0 = len(est)
    assert ros.spin_until(lambda: len(est) > e0 + 10)
    assert all(m.angular_velocity.x == pytest.approx(2.0, rel=0.01) for m in est[e0 + 5 :])

    def mismatched() -> bool:
        s = _status(diag, f"{node}:")
        return (
            s is not None
            and s.level == DiagnosticStatus.WARN
            and dict((k.key, k.value) for k in s.values)["regime"] == "mismatched-quadratic"
        )

    assert ros.spin_until(mismatched, 5.0)
    values = dict((k.key, k.value) for k in _status(diag, f"{node}:").values)  # type: ignore[union-attr]
    assert float(values["sensitivity_hz_per_rad_s"]) < 1e-2
    zero = coupled_frequencies(mode_matched_point(vdc_sense=5.0), 0.0)
    assert float(values["zero_rate_split_hz"]) > 1e3 * float(zero.split_hz)


def test_estimator_drops_impossible_frequencies(ros: Ros) -> None:
    ros.rate_estimator(follow_simulator=False, noise=False)
    est = ros.collect(Imu, "rate_estimate")
    pub = ros.probe.create_publisher(Vector3Stamped, "modal_frequencies", 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    op = mode_matched_point(vdc_sense=5.0)
    good = coupled_frequencies(op, 1.5)
    pairs = [
        (1000.0, 1001.0, 1.0),  # a split, but a sum this device never has
        (float(good.upper_hz), float(good.lower_hz), 1.0),  # upper below lower
        (math.nan, 14843.0, 1.0),
        (float(good.lower_hz), float(good.upper_hz), 0.5),  # not a whirl sign
        (float(good.lower_hz), float(good.upper_hz), -1.0),  # the good one, last
    ]
    for k, (lo, hi, z) in enumerate(pairs):
        msg = Vector3Stamped()
        msg.header.stamp.sec = 100 + k
        msg.header.frame_id = "gyro_frame"
        msg.vector.x, msg.vector.y, msg.vector.z = lo, hi, z
        pub.publish(msg)
    assert ros.spin_until(lambda: len(est) >= 1)
    ros.spin_for(0.2)
    assert len(est) == 1
    m = est[0]
    assert m.header.stamp.sec == 104 and m.header.frame_id == "gyro_frame"
    assert m.angular_velocity.x == pytest.approx(-1.5, rel=1e-6)


def test_profile_runs_without_command_on_chosen_axis(ros: Ros) -> None:
    ros.gyro_sim(
        noise=False,
        profile="sine",
        profile_amplitude=1.0,
        profile_period=0.5,
        sensitive_axis="y",
        frame_id="gyro",
    )
    imu = ros.collect(Imu, "imu/data_raw")
    assert ros.spin_until(lambda: len(imu) > 120)
    ys = np.array([m.angular_velocity.y for m in imu])
    assert ys.max() > 0.9 and ys.min() < -0.9
    assert all(m.angular_velocity.x == 0.0 and m.header.frame_id == "gyro" for m in imu)
    assert imu[-1].angular_velocity_covariance[0] >= 1e6
    assert imu[-1].angular_velocity_covariance[4] < 1e-6
    # A command takes over from the profile.
    ros.command(y=0.25)
    assert ros.spin_until(
        lambda: all(m.angular_velocity.y == pytest.approx(0.25, rel=1e-6) for m in imu[-5:])
    )


def test_dumped_parameter_set_restarts(ros: Ros) -> None:
    """A state reachable live (vdc_drive stored while mode_match is true) loads at start-up.

    `ros2 param dump` of a running gyro_sim followed by `--params-file` must not be refused.
    """
    sim = ros.gyro_sim(noise=False, mode_match=True, vdc_sense=5.0, vdc_drive=11.0)
    assert sim.get_parameter("vdc_drive").value == 11.0
    # The stored drive bias is the one used once mode matching is switched off.
    node = f"{ros.ns}/gyro_sim"
    (r,) = ros.set_node_params(node, mode_match=False)
    assert r.successful, r.reason
    assert sim.op.vdc_drive == 11.0
    # A live change of vdc_drive alone while matched is still refused with its reason.
    (r,) = ros.set_node_params(node, mode_match=True)
    assert r.successful, r.reason
    (r,) = ros.set_node_params(node, vdc_drive=12.0)
    assert not r.successful and "mode_match" in r.reason


def test_default_simulator_node_is_relative_to_namespace(ros: Ros) -> None:
    """Under a namespace, rate_estimator follows the gyro_sim in its own namespace."""
    ros.gyro_sim(noise=False, vdc_sense=7.0)
    estimator = ros.add(
        RateEstimatorNode(**ros._kwargs({}))  # no simulator_node: the default, relative
    )
    assert ros.spin_until(lambda: estimator.get_parameter("vdc_sense").value == 7.0)


# --- physical error sources ------------------------------------------------------------------
def test_temperature_published_and_taken_as_input(ros: Ros) -> None:
    """imu/temperature carries the on-chip sensor (degC); the `temperature` topic moves T."""
    from sensor_msgs.msg import Temperature

    ros.gyro_sim(
        noise=False,
        publish_rate=100.0,
        temperature_input=True,
        temperature_sensor_noise_k=0.0,
    )
    temps = ros.collect(Temperature, "imu/temperature")
    freq = ros.collect(Vector3Stamped, "modal_frequencies")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    assert ros.spin_until(lambda: len(temps) > 5)
    assert temps[-1].temperature == pytest.approx(300.0 - 273.15)
    assert temps[-1].header.frame_id == "imu_link"
    f_cold = freq[-1].vector.x
    pub = ros.probe.create_publisher(Temperature, "temperature", 10)
    hot = Temperature()
    hot.temperature = 310.0 - 273.15
    bad = Temperature()
    bad.temperature = math.nan

    def hot_now() -> bool:
        pub.publish(bad)
        pub.publish(hot)
        return bool(temps) and temps[-1].temperature == pytest.approx(310.0 - 273.15)

    assert ros.spin_until(hot_now)
    ros.spin_for(0.3)  # the frequencies of that sample may come after its temperature
    # Silicon softens when warm: the modes fall by about 30 ppm/K.
    ratio = (freq[-1].vector.x - f_cold) / f_cold / 10.0
    assert -60e-6 < ratio < -20e-6
    # The NaN is dropped and counted; the budget's keys are in the diagnostics.
    assert ros.spin_until(
        lambda: (
            (s := _status(diag, f"{ros.ns}/gyro_sim")) is not None
            and int(dict((kv.key, kv.value) for kv in s.values)["dropped_commands"]) > 0
        ),
        5.0,
    )
    values = {kv.key: kv.value for kv in _status(diag, f"{ros.ns}/gyro_sim").values}  # type: ignore[union-attr]
    assert values["grade"] in ("navigation", "tactical", "rate")
    assert float(values["arw_rad_s_per_sqrt_hz"]) == 0.0  # the ideal sensor
    assert {"share_thermomechanical", "rate_error_temperature_coefficient_rad_s_per_k"} <= set(
        values
    )


def test_carrier_amplitude_near_the_gap_refused_with_the_reason(ros: Ros) -> None:
    ros.gyro_sim(noise=True, publish_rate=50.0)
    gs = f"{ros.ns}/gyro_sim"
    (result,) = ros.set_node_params(gs, amplitude_drive_m=0.7e-6)
    assert not result.successful
    assert "third of the" in result.reason and "amplitude_drive_m" in result.reason
    (ok,) = ros.set_node_params(gs, amplitude_drive_m=0.1e-6)
    assert ok.successful
    assert ros.get_params(gs, "amplitude_drive_m") == [0.1e-6]
    with pytest.raises(StartupError, match="third of the"):
        ros.gyro_sim(amplitude_sense_m=0.7e-6)


def test_compensated_estimator_matches_gyro_sim_under_a_ramp(ros: Ros) -> None:
    """With compensation, rate_estimator pairs each sample with its sensed temperature."""
    ros.gyro_sim(
        noise=True,
        publish_rate=100.0,
        temperature_rate_k_per_s=0.5,
        temperature_compensation=True,
        profile="constant",
        profile_amplitude=20.0,
    )
    ros.rate_estimator(temperature_compensation=True)
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    assert ros.spin_until(lambda: len(est) > 100 and len(imu) > 100, 20.0)
    by_stamp = {_stamp_ns(m): m.angular_velocity.x for m in imu}
    pairs = [
        (by_stamp[_stamp_ns(m)], m.angular_velocity.x) for m in est if _stamp_ns(m) in by_stamp
    ]
    assert len(pairs) > 50
    same = sum(a == b for a, b in pairs)
    # A sample whose temperature arrives after its frequencies uses the one before.
    assert same >= 0.9 * len(pairs)


# The three-axis unit -------------------------------------------------------------------------
_XYZ = {"sensitive_axis": "xyz", "device_spread": 0.002, "seed": 3, "publish_rate": 200.0}


def _rates(m: Imu) -> tuple[float, float, float]:
    v = m.angular_velocity
    return (v.x, v.y, v.z)


def test_xyz_imu_carries_three_rates_and_rate_estimator_reproduces_it(ros: Ros) -> None:
    """Three gyros, each its own device: one Imu with three rates and three variances, and
    rate_estimator, set to the same axes, seed and spread, gives the same rates bit for bit."""
    sim = ros.gyro_sim(**_XYZ, misalignment_std_rad=1e-3)
    ros.rate_estimator(sensitive_axis="xyz", device_spread=0.002, seed=3)
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    freq = {a: ros.collect(Vector3Stamped, f"modal_frequencies/{a}") for a in "xyz"}
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    ros.command(1.0, -2.0, 3.0)
    assert ros.spin_until(lambda: len(est) > 200 and len(imu) > 200, 20.0)
    m = imu[-1]
    cov = list(m.angular_velocity_covariance)
    assert all(0.0 < cov[4 * i] < 1e-2 for i in range(3))
    assert cov[0] != cov[4] != cov[8]  # each gyro its own device, hence its own variance
    assert _rates(m) == pytest.approx((1.0, -2.0, 3.0), abs=0.05)
    assert all(len(freq[a]) > 100 for a in "xyz")
    by_stamp = {_stamp_ns(m): _rates(m) for m in imu}
    pairs = [(by_stamp[_stamp_ns(e)], _rates(e)) for e in est if _stamp_ns(e) in by_stamp]
    assert len(pairs) > 150
    assert all(a == b for a, b in pairs)
    # Diagnostics per axis: each gyro's own matched drive bias, pull-in and misalignment.
    gs = f"{ros.ns}/gyro_sim: CBERB FM gyroscope"
    assert ros.spin_until(lambda: _status(diag, gs) is not None, 5.0)
    values = {k.key: k.value for k in _status(diag, gs).values}
    setup = sim.axes
    assert setup is not None
    for i, a in enumerate("xyz"):
        assert float(values[f"{a}.vdc_drive_v"]) == pytest.approx(setup.ops[i].vdc_drive, rel=1e-8)
        assert float(values[f"{a}.pull_in_sense_v"]) == pytest.approx(
            setup.ops[i].sense.pull_in_v, rel=1e-8
        )
        angles = [float(v) for v in values[f"{a}.misalignment_rad"].split(",")]
        assert angles == pytest.approx(setup.angles_rad(i), rel=1e-8)
    drives = {values[f"{a}.vdc_drive_v"] for a in "xyz"}
    assert len(drives) == 3


def test_xyz_refusals_name_the_axis(ros: Ros) -> None:
    """A drawn device that cannot run is refused at start-up naming its axis; a live change
    between one axis and xyz is refused with the reason, the node keeps running."""
    with pytest.raises(StartupError, match=r"axis [xyz] \(device_spread=0.05, seed=1\)"):
        ros.gyro_sim(sensitive_axis="xyz", device_spread=0.05, seed=1)
    ros.gyro_sim(publish_rate=50.0)
    (r,) = ros.set_node_params(f"{ros.ns}/gyro_sim", sensitive_axis="xyz")
    assert not r.successful and "start-up" in r.reason
    (r,) = ros.set_node_params(f"{ros.ns}/gyro_sim", sensitive_axis="y")
    assert r.successful


def test_xyz_gyro_sim_is_cberb_simulate_bit_for_bit(ros: Ros, tmp_path: Any) -> None:
    """For one seed the running node's three frequency streams and its Imu are the bag
    `cberb simulate` writes for the same settings, sample for sample."""
    from cberb_ros.bags import BagReader, decode_imu, decode_vector3_stamped
    from cberb_ros.bags.config import GyroConfig
    from cberb_ros.bags.simulate import simulate_bag
    from cberb_ros.interfaces import IMU_DATA_RAW, axis_frequencies_topic

    params = {
        **_XYZ,
        "misalignment_std_rad": 1e-3,
        "profile": "sine",
        "profile_amplitude": 2.0,
        "profile_period": 1.5,
    }
    ros.gyro_sim(**params)
    freq = {a: ros.collect(Vector3Stamped, f"modal_frequencies/{a}") for a in "xyz"}
    imu = ros.collect(Imu, "imu/data_raw")
    assert ros.spin_until(lambda: all(len(freq[a]) > 150 for a in "xyz") and len(imu) > 150, 20.0)
    config = GyroConfig.from_parameters(params, source="simulate")
    simulate_bag(tmp_path / "b", config, duration_s=20.0)
    with BagReader(tmp_path / "b") as reader:
        raw = reader.read_messages()
    period = 5_000_000
    for a in "xyz":
        bag = decode_vector3_stamped(raw[axis_frequencies_topic(a)].payloads).xyz
        got = np.array([(m.vector.x, m.vector.y, m.vector.z) for m in freq[a]])
        stamps = np.array([_stamp_ns(m) for m in freq[a]])
        k0 = int(np.flatnonzero(bag[:, 0] == got[0, 0])[0])
        k = k0 + (stamps - stamps[0]) // period
        np.testing.assert_array_equal(bag[k], got)
    sim_imu = decode_imu(raw[IMU_DATA_RAW].payloads)
    x = freq["x"]
    k0 = int(
        np.flatnonzero(
            decode_vector3_stamped(raw[axis_frequencies_topic("x")].payloads).xyz[:, 0]
            == x[0].vector.x
        )[0]
    )
    t0 = _stamp_ns(x[0]) - k0 * period  # the node's first sample
    rel = (np.array([_stamp_ns(m) for m in imu]) - t0) // period
    np.testing.assert_array_equal(
        sim_imu.angular_velocity_rad_s[rel], np.array([_rates(m) for m in imu])
    )


def test_xyz_compensated_estimator_matches_gyro_sim_under_a_ramp(ros: Ros) -> None:
    """With compensation every gyro inverts at the unit's one sensed temperature, and
    rate_estimator pairs each axis' frequencies with the temperature of their stamp."""
    ros.gyro_sim(
        **_XYZ,
        noise=True,
        temperature_rate_k_per_s=0.5,
        temperature_compensation=True,
        profile="constant",
        profile_amplitude=20.0,
    )
    ros.rate_estimator(
        sensitive_axis="xyz", device_spread=0.002, seed=3, temperature_compensation=True
    )
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    assert ros.spin_until(lambda: len(est) > 150 and len(imu) > 150, 20.0)
    by_stamp = {_stamp_ns(m): _rates(m) for m in imu}
    pairs = [(by_stamp[_stamp_ns(e)], _rates(e)) for e in est if _stamp_ns(e) in by_stamp]
    assert len(pairs) > 100
    assert all(abs(r - 20.0) < 0.5 for r in pairs[-1][0])
    same = sum(a == b for a, b in pairs)
    assert same >= 0.9 * len(pairs)  # a late temperature: the one before is used
    name = f"{ros.ns}/rate_estimator: CBERB rate estimator"
    assert ros.spin_until(lambda: _status(diag, name) is not None, 5.0)
    values = {k.key: k.value for k in _status(diag, name).values}
    assert float(values["z.rate_estimate_rad_s"]) == pytest.approx(20.0, abs=0.5)
    assert values["sensitive_axis"] == "xyz" and "z.misalignment_rad" not in values


def test_xyz_live_bias_change_rematches_every_gyro_and_the_estimator_follows(ros: Ros) -> None:
    """A new sense bias gives each gyro its own new matched drive bias; rate_estimator
    follows it and keeps reproducing the Imu; a bias beyond one gyro's pull-in is refused
    naming that gyro, and the unit keeps running."""
    # Small carrier amplitudes: near pull-in the amplitude limit would refuse first.
    sim = ros.gyro_sim(**_XYZ, amplitude_sense_m=1e-9, amplitude_drive_m=1e-9)
    est_node = ros.rate_estimator(sensitive_axis="xyz", device_spread=0.002, seed=3)
    imu = ros.collect(Imu, "imu/data_raw")
    est = ros.collect(Imu, "rate_estimate")
    ros.command(0.5, 1.0, -1.5)
    assert ros.spin_until(lambda: len(est) > 20, 20.0)
    before = sim.axes
    assert before is not None
    (r,) = ros.set_node_params(f"{ros.ns}/gyro_sim", vdc_sense=6.0)
    assert r.successful, r.reason
    assert ros.spin_until(lambda: est_node.get_parameter("vdc_sense").value == 6.0)
    after = sim.axes
    assert after is not None and est_node.axes == after
    for b, a in zip(before.ops, after.ops, strict=True):
        assert a.vdc_sense == 6.0 and a.vdc_drive != b.vdc_drive
    n0 = len(est)
    assert ros.spin_until(lambda: len(est) > n0 + 40, 10.0)
    by_stamp = {_stamp_ns(m): _rates(m) for m in imu}
    late = [(by_stamp[_stamp_ns(e)], _rates(e)) for e in est[n0:] if _stamp_ns(e) in by_stamp]
    assert len(late) > 20 and all(a == b for a, b in late)
    # 34.1 V: below the nominal pull-in (34.31 V), beyond the z gyro's (34.04 V).
    r = ros.set_params_atomically(f"{ros.ns}/gyro_sim", vdc_sense=34.1, mode_match=False)
    assert not r.successful and "axis z" in r.reason and "pull-in" in r.reason
    assert sim.get_parameter("vdc_sense").value == 6.0
    n1 = len(imu)
    assert ros.spin_until(lambda: len(imu) > n1 + 10, 5.0)


def test_xyz_driven_by_a_truth_imu(ros: Ros) -> None:
    """input=imu: the unit takes the truth's whole angular velocity (and its specific force,
    each gyro in its own frame); spin_rate_applied carries what each gyro applied."""
    angles = (1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
    sim = ros.gyro_sim(**_XYZ, noise=False, input="imu", misalignment_rad=angles)
    truth = ros.probe.create_publisher(Imu, "truth/imu", 10)
    imu = ros.collect(Imu, "imu/data_raw")
    applied = ros.collect(Vector3Stamped, "spin_rate_applied")
    msg = Imu()
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = 1.0, -2.0, 3.0
    msg.linear_acceleration.z = 9.81
    ros.probe.create_timer(0.02, lambda: truth.publish(msg))
    assert ros.spin_until(
        lambda: bool(imu) and abs(imu[-1].angular_velocity.z - 3.0) < 0.01 and len(applied) > 5,
        20.0,
    )
    a = applied[-1].vector
    # Gyro x sees 1e-3 of the y rate (its misalignment), the others the body rate.
    assert (a.x, a.y, a.z) == (1.0 + 1e-3 * -2.0, -2.0, 3.0)
    assert sim.truth_acceleration_m_s2 == (0.0, 0.0, 9.81)
    # The ideal unit under 1 g: each gyro's estimate is the model's at its applied rate and
    # the specific force in its own frame.
    from cberb_ros.sensor.noise import NoiseSettings
    from cberb_ros.sensor.three_axis import ThreeAxisGyro

    assert sim.axes is not None
    model = ThreeAxisGyro(sim.axes, NoiseSettings(enabled=False), sample_rate_hz=200.0, seed=3)
    s = model.step(1.0, -2.0, 3.0, (0.0, 0.0, 9.81))
    assert _rates(imu[-1]) == tuple(g.rate_estimate_rad_s for g in s)
    assert s.z.rate_estimate_rad_s != 3.0  # the force moved it


def test_side_topics_follow_their_subscribers_and_the_input_is_taken_per_tick(ros: Ros) -> None:
    """The side topics go out only while subscribed (the matched event keeps count), and the
    rate input is taken at gyro_sim's ticks rather than by the executor."""
    sim = ros.gyro_sim(noise=False)
    imu = ros.collect(Imu, "imu/data_raw")
    assert sim._sub not in list(sim.subscriptions)  # no executor services it ...
    ros.command(x=1.5)
    assert ros.spin_until(lambda: _settled(imu, 1.5, 0.01))  # ... yet the command is applied
    side = (sim._pub_freq, sim._pub_temp, sim._pub_applied)
    assert not any(t.heard for t in side)
    freq: list[Vector3Stamped] = []
    sub = ros.probe.create_subscription(Vector3Stamped, "modal_frequencies", freq.append, RELIABLE)
    assert ros.spin_until(lambda: len(freq) >= 10, 10.0)
    assert sim._pub_freq.heard and not sim._pub_temp.heard and not sim._pub_applied.heard
    assert ros.spin_until(lambda: _stamp_ns(imu[-1]) > _stamp_ns(freq[-1]))
    assert {_stamp_ns(m) for m in freq} <= {_stamp_ns(m) for m in imu}  # the same samples
    ros.probe.destroy_subscription(sub)
    assert ros.spin_until(lambda: not sim._pub_freq.heard, 10.0)
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 20)  # imu/data_raw goes on regardless


def test_a_command_from_a_publisher_that_leaves_at_once_is_applied(ros: Ros) -> None:
    """One command from a publisher that leaves right after it (``ros2 topic pub --once``):
    the next tick takes it from the subscription's queue."""
    ros.gyro_sim(noise=False)
    imu = ros.collect(Imu, "imu/data_raw")
    ros.command(x=0.75)
    assert ros.spin_until(lambda: _settled(imu, 0.75, 0.01))
    ros.keep_publishing(ros._cmd_pub, None)
    ros.probe.destroy_publisher(ros._cmd_pub)
    once = ros.probe.create_publisher(Vector3Stamped, "spin_rate_cmd", 10)
    assert ros.spin_until(lambda: once.get_subscription_count() > 0, 10.0)
    msg = Vector3Stamped()
    msg.vector.x = -1.25
    once.publish(msg)
    ros.probe.destroy_publisher(once)
    assert ros.spin_until(lambda: _settled(imu, -1.25, 0.01), 10.0)
