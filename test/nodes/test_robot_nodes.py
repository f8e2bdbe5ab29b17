"""The robot-stack nodes: truth_imu, gaussian_imu, ahrs_filter, with real messages.

In one process (the chains `cberb ahrs` runs) and as separate processes through their
console scripts, as a robot stack starts them.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.nodes.robot_chain import CHAINS, ChainOptions, run_chains  # noqa: E402
from cberb_ros.robot.metrics import attitude_errors  # noqa: E402
from cberb_ros.robot.trajectory import STANDARD_GRAVITY_M_S2  # noqa: E402

# exclusive: the chains' heading error counts lost samples, so the run needs both cores.
pytestmark = [pytest.mark.ros, pytest.mark.exclusive]

DEADLINE_S = 30.0
DURATION_S = 8.0


def _domain(offset: int = 0) -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "")
    base = int(env) if env.strip() else 101 + os.getpid() % 100
    return (base + offset) % 230


@pytest.fixture(scope="module")
def chains() -> object:
    # The device without its mode-matching loop, so that gravity's dead band shows at rest
    # (the chains' default holds the match: test_demo checks that side).
    options = ChainOptions(
        duration_s=DURATION_S, chains=CHAINS, gyro_sim={"mode_match_tracking": False}
    )
    return run_chains(options)


def test_truth_messages_carry_the_closed_form(chains: object) -> None:
    c = chains
    t = c.truth_time_s
    moving = t >= 0.0
    assert np.count_nonzero(moving) >= 0.9 * DURATION_S * c.rate_hz
    expected = c.trajectory.at(t[moving]).orientation
    got = c.truth_orientation[moving]
    same_sign = np.where(np.sum(got * expected, axis=1, keepdims=True) < 0, -got, got)
    assert_allclose(same_sign, expected, atol=1e-12)  # float64 on the wire


def test_each_chain_publishes_every_sample_with_finite_errors(chains: object) -> None:
    c = chains
    assert set(c.results) == set(CHAINS), c.missing  # every chain ran (the CBERB ones too)
    for name, res in c.results.items():
        counts = res.record.counts
        assert counts["published"] >= 0.9 * DURATION_S * c.rate_hz, (name, counts)
        assert counts["dropped"] == 0 and counts["out_of_order"] == 0, (name, counts)
        s = res.summary
        assert all(math.isfinite(v) for v in s.as_dict().values()), (name, s)
        assert s.duration_s >= 0.95 * DURATION_S


def test_errors_follow_each_gyro_s_physics(chains: object) -> None:
    c = chains
    ideal = c.results["ideal"].summary
    # The filter's own floor: after the script's turns the heading returns (first-order
    # integration transients only; a lost sample mid-turn costs ~ rate x step / 2).
    assert abs(ideal.heading_final_rad) < 0.01
    assert ideal.tilt_final_rad < 0.01
    g = c.results["gaussian"]
    predicted = g.predicted
    # The turn-on bias's vertical integral, within 20 % plus the white noise's 5 sigma
    # and the ideal chain's floor (the Gauss-Markov part adds ~1 % over 5 s).
    slack = (
        0.2 * abs(predicted["heading_bias_final_rad"])
        + 5 * predicted["heading_white_1sigma_final_rad"]
        + 0.01
    )
    assert abs(g.summary.heading_final_rad - predicted["heading_bias_final_rad"]) < slack
    # Tilt: the horizontal bias over the gain, a few times at most while the body turns.
    assert g.summary.tilt_max_rad < 3 * predicted["tilt_bias_level_rad"] + 0.01
    # The CBERB gyro without its acceleration input: white noise, no turn-on bias. Its
    # heading is a random walk (5 sigma) on top of what its zero-order hold of the truth
    # costs in the short form's fast turns. A tick late by d back-fills its samples with the
    # truth it holds; in the 8 s script's turns (up to 5 rad/s, 14 rad/s^2) one stall of this
    # shared executor costs up to rate x d, 0.05 to 0.1 rad seen on a loaded machine (the
    # ideal chain, fed without a hold, stays within 0.01). 0.15 rad: still a tenth of the
    # chain with gravity.
    nog = c.results["cberb_no_g"]
    p = nog.predicted
    assert abs(nog.summary.heading_final_rad) < 5 * p["heading_white_1sigma_final_rad"] + 0.15
    assert nog.summary.tilt_final_rad < 5 * p["tilt_white_rms_rad"] + 0.03
    assert np.all(np.abs(nog.gyro_error["static_mean_rad_s"]) < 0.01)
    # With it, at rest near mode matching each gyro reads the split gravity reopens: the
    # budget's dead band times the force on its device axes (x: drive, y: sense, z: axial).
    cb = c.results["cberb"]
    rest = np.abs(cb.gyro_error["static_mean_rad_s"])
    predicted_rest = np.array(cb.record.gyro["predicted_rest_error_rad_s"])
    assert_allclose(rest[:2], predicted_rest[:2], rtol=0.1)  # white noise, 1.2 s: 1e-3 rad/s
    assert rest[2] < predicted_rest[2] + 0.01
    # ... which the filter integrates: far beyond the white-noise chain's error.
    assert cb.summary.attitude_rms_rad > 10 * nog.summary.attitude_rms_rad


def _stamp(msg: Imu) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _wxyz(msg: Imu) -> np.ndarray:
    q = msg.orientation
    return np.array([q.w, q.x, q.y, q.z])


def _command(script: str, module: str) -> list[str]:
    found = shutil.which(script) or shutil.which(script, path=str(Path(sys.executable).parent))
    return [found] if found else [sys.executable, "-m", module]


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[tuple[int, list[subprocess.Popen[bytes]]]]:
    domain = _domain(31)
    procs: list[subprocess.Popen[bytes]] = []
    with contextlib.ExitStack() as logs:
        for script, args in (
            ("truth_imu", ["-p", "trajectory_duration:=20.0"]),
            ("gaussian_imu", ["-p", "bias_stddev:=0.0", "-p", "seed:=3"]),
            ("ahrs_filter", []),
        ):
            out = logs.enter_context(open(tmp_path / f"{script}.log", "wb"))
            command = [*_command(script, f"cberb_ros.nodes.{script}"), "--ros-args", *args]
            procs.append(subprocess.Popen(command, env=_env(domain), stdout=out, stderr=out))
        try:
            yield domain, procs
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait(timeout=10)


def test_console_scripts_chain_and_exit_cleanly(
    processes: tuple[int, list[subprocess.Popen[bytes]]],
) -> None:
    domain, procs = processes
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("robot_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: dict[str, list[Imu]] = {"truth": [], "raw": [], "data": []}
    for key, topic in (("truth", "/truth/imu"), ("raw", "/imu/data_raw"), ("data", "/imu/data")):
        node.create_subscription(Imu, topic, got[key].append, qos_profile_sensor_data)
    try:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline and min(len(v) for v in got.values()) < 200:
            ex.spin_once(timeout_sec=0.05)
        assert min(len(v) for v in got.values()) >= 200, {k: len(v) for k, v in got.items()}
        truth = got["truth"][-1]
        acc = truth.linear_acceleration
        assert math.isclose(math.hypot(acc.x, acc.y, acc.z), STANDARD_GRAVITY_M_S2, rel_tol=1e-9)
        raw = got["raw"][-1]
        # REP 145: the gyro-only Imu marks orientation and acceleration as not provided.
        assert raw.orientation_covariance[0] == -1.0
        assert raw.linear_acceleration_covariance[0] == -1.0
        truth_at = {_stamp(m): m for m in got["truth"]}
        pairs = [(m, truth_at[_stamp(m)]) for m in got["data"] if _stamp(m) in truth_at]
        assert len(pairs) >= 100
        est = np.array([_wxyz(m) for m, _ in pairs])
        true = np.array([_wxyz(t) for _, t in pairs])
        assert_allclose(np.linalg.norm(est, axis=1), 1.0, atol=1e-5)
        # Aligned from the truth; no turn-on bias (bias_stddev 0), white noise and the
        # Gauss-Markov bias only: within 0.02 rad over the first seconds of the script.
        errors = attitude_errors(np.zeros(len(pairs)), est, true)
        assert np.max(errors.attitude_rad) < 0.02
        assert pairs[-1][0].orientation_covariance[0] != -1.0  # orientation provided
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()
    for p in procs:
        p.send_signal(signal.SIGINT)
    for p in procs:
        assert p.wait(timeout=DEADLINE_S) == 0


@pytest.mark.parametrize(
    ("script", "args", "words"),
    [
        ("gaussian_imu", ["-p", "stddev:=-1.0"], "stddev=-1"),
        ("truth_imu", ["-p", "publish_rate:=0.5"], "publish_rate=0.5"),
        ("ahrs_filter", ["-p", "gain:=true"], "gain"),
    ],
)
def test_bad_startup_parameter_exits_2_with_one_line(
    script: str, args: list[str], words: str
) -> None:
    run = subprocess.run(
        [*_command(script, f"cberb_ros.nodes.{script}"), "--ros-args", *args],
        env=_env(_domain(32)),
        capture_output=True,
        timeout=60,
    )
    err = run.stderr.decode().strip()
    assert run.returncode == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"{script}: error:") and words in err, err


def test_non_finite_input_is_dropped_counted_and_reported() -> None:
    """A NaN rate never reaches an output; the count shows on /diagnostics as a WARN."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter

    from cberb_ros.nodes._ahrs_filter_node import AhrsFilterNode
    from cberb_ros.nodes._gaussian_imu_node import GaussianImuNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=_domain(33))
    ns = f"/robot_nan_{os.getpid()}"
    kwargs = {"context": ctx, "namespace": ns}
    gauss = GaussianImuNode(**kwargs, parameter_overrides=[Parameter("bias_stddev", value=0.0)])
    ahrs = AhrsFilterNode(**kwargs)
    probe = Node("probe", **kwargs)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (gauss, ahrs, probe):
        ex.add_node(n)
    raw: list[Imu] = []
    data: list[Imu] = []
    diag: list[DiagnosticArray] = []
    probe.create_subscription(Imu, "imu/data_raw", raw.append, qos_profile_sensor_data)
    probe.create_subscription(Imu, "imu/data", data.append, qos_profile_sensor_data)
    probe.create_subscription(DiagnosticArray, "/diagnostics", diag.append, 10)
    truth_pub = probe.create_publisher(Imu, "truth/imu", 10)
    gyro_pub = probe.create_publisher(Imu, "imu/data_raw", 10)  # a second, faulty gyro

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    try:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline and not (
            truth_pub.get_subscription_count() >= 2 and gyro_pub.get_subscription_count() >= 2
        ):
            spin(0.05)
        for k in range(40):
            msg = Imu()
            msg.header.stamp.sec, msg.header.stamp.nanosec = 100, k * 5_000_000
            msg.orientation.w = 1.0
            msg.linear_acceleration.z = STANDARD_GRAVITY_M_S2
            msg.angular_velocity.z = math.nan if k == 20 else 0.1
            truth_pub.publish(msg)
            if k == 30:
                bad = Imu()
                bad.header.stamp.sec, bad.header.stamp.nanosec = 100, k * 5_000_000 + 1
                bad.angular_velocity.x = math.inf
                gyro_pub.publish(bad)
            spin(0.01)
        spin(1.5)  # a diagnostics report
        assert gauss.counts["dropped"] == 1 and gauss.counts["published"] == 39
        assert ahrs.counts["dropped"] >= 1
        assert data and all(
            math.isfinite(v)
            for m in data
            for v in (m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z)
        )
        assert all(math.isfinite(m.angular_velocity.z) for m in raw if m.angular_velocity.x == 0)
        statuses = [s for a in diag for s in a.status]
        gauss_status = [s for s in statuses if s.name == f"{ns}/gaussian_imu: Gaussian IMU"]
        assert gauss_status and gauss_status[0].level == b"\x01"  # WARN: a drop since last
        assert dict((kv.key, kv.value) for kv in gauss_status[0].values)["dropped"] == "1"
        ahrs_status = [s for s in statuses if s.name == f"{ns}/ahrs_filter: attitude filter"]
        assert ahrs_status and "dropped" in ahrs_status[0].message
    finally:
        for n in (gauss, ahrs, probe):
            ex.remove_node(n)
            n.destroy_node()
        ctx.try_shutdown()
