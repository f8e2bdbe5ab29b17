"""Faults: rate_estimator killed with SIGKILL and restarted; `cberb record` killed at 1 kHz.

The short recorder kill (200 Hz, ~500 messages) is test/bags/test_bagcmd_live.py::
test_sigkill_then_bag_repair_recovers_what_was_flushed; the long one, here, records 1 kHz
data for a minute before the kill.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

import _rosutil as ru  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.bags import BagReader  # noqa: E402

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
# Once the restarted rate_estimator follows gyro_sim, its first estimate within:
RESUME_AFTER_FOLLOWING_S = 2.0


def _gids(probe: ru.Probe, topic: str) -> set[bytes]:
    return {bytes(i.endpoint_gid) for i in probe.node.get_publishers_info_by_topic(topic)}


def _wait_until_following(probe: ru.Probe, node: str, vdc_sense: float, est: ru.Proc) -> float:
    """Poll ``node``'s vdc_sense until it reads ``vdc_sense``; the monotonic time it did.

    A fresh client each call: the killed process's service lingers in the graph, and a request
    it swallowed never completes.
    """
    deadline = time.monotonic() + ru.DEADLINE_S
    while time.monotonic() < deadline:
        assert est.alive(), est.tail()
        client = probe.node.create_client(GetParameters, f"{node}/get_parameters")
        try:
            if probe.spin_until(client.service_is_ready, 0.2):
                future = client.call_async(GetParameters.Request(names=["vdc_sense"]))
                if probe.spin_until(future.done, 0.3):
                    value = future.result().values[0]
                    if (
                        value.type == ParameterType.PARAMETER_DOUBLE
                        and value.double_value == vdc_sense
                    ):
                        return time.monotonic()
                else:
                    client.remove_pending_request(future)
        finally:
            probe.node.destroy_client(client)
        probe.spin_for(0.05)
    raise AssertionError(f"{node} never took vdc_sense={vdc_sense}: {est.tail()}")


@pytest.mark.parametrize(
    "cycles",
    [
        # One rerun for the short form only: about one restart in 60 stalls gyro_sim for
        # 1.0 s on this machine, Fast DDS's shared-memory health-check timeout after a peer
        # is SIGKILLed (not our code). The rerun asserts exactly the same; the slow form,
        # 10 cycles, runs without reruns.
        pytest.param(1, id="short", marks=pytest.mark.flaky(reruns=1)),
        pytest.param(10, id="slow", marks=[pytest.mark.slow, pytest.mark.timeout(900)]),
    ],
)
def test_rate_estimator_sigkill_and_restart(probe: ru.Probe, spawn: Any, cycles: int) -> None:
    """Estimates resume within 2 s of the restarted rate_estimator having met gyro_sim.

    gyro_sim runs at a non-default sense bias (6 V), so the restarted rate_estimator, which
    starts at 5 V, drops every pair until it has taken gyro_sim's value through its start-up
    get_parameters query. That it reads 6 V (polled by the probe) proves both processes have
    discovered each other; from that moment estimates must flow within 2 s, all equal to the
    commanded rate. The time from the restart itself (process start-up, imports, DDS discovery:
    measured 1-5 s here, some discoveries between two participants take ~2 s longer than
    others) is reported, and bounded only by the general deadline; so is the time from the
    probe's discovery of the new ``rate_estimate`` publisher (a new endpoint GID: the killed
    one's endpoint lingers in the graph until its lease runs out). "gyro_sim unaffected": its
    modal_frequencies stamps stay on the grid, one period apart, from before the first kill to
    after the last restart, and it exits cleanly.
    """
    period_ns = 5_000_000
    rate = 2.0
    vdc_sense = 6.0
    ns = spawn.namespace()
    sim = spawn.node(
        "gyro_sim",
        {"noise": False, "vdc_sense": vdc_sense, "profile": "constant", "profile_amplitude": rate},
        ns,
    )
    est_params = {"simulator_node": f"{ns}/gyro_sim"}
    freq = ru.StampLog()
    estimates: list[tuple[float, float]] = []  # (receipt monotonic s, angular_velocity.x)
    probe.node.create_subscription(Vector3Stamped, f"{ns}/modal_frequencies", freq.add, RELIABLE)
    probe.node.create_subscription(
        Imu,
        f"{ns}/rate_estimate",
        lambda m: estimates.append((time.monotonic(), m.angular_velocity.x)),
        RELIABLE,
    )
    topic = f"{ns}/rate_estimate"
    est = spawn.node("rate_estimator", est_params, ns, tag="rate_estimator_0")
    assert probe.spin_until(lambda: len(estimates) >= 20 and len(freq) >= 100), (
        f"{len(estimates)} estimates, {len(freq)} frequencies: {est.tail()}, {sim.tail()}"
    )
    timings = []  # (restart to discovery, to following, to first estimate), s

    def kill_and_restart(old: ru.Proc, k: int) -> ru.Proc:
        known = _gids(probe, topic)
        assert old.kill9() == -signal.SIGKILL
        t_kill = time.monotonic()
        probe.spin_for(1.0)
        assert not [t for t, _ in estimates if t > t_kill + 0.5], "estimates from a dead process"
        n = len(estimates)
        t_start = time.monotonic()
        new = spawn.node("rate_estimator", est_params, ns, tag=f"rate_estimator_{k}")
        assert probe.spin_until(lambda: bool(_gids(probe, topic) - known) or not new.alive()), (
            f"restarted rate_estimator never discovered: {new.tail()}"
        )
        t_disc = time.monotonic()
        t_follow = _wait_until_following(probe, f"{ns}/rate_estimator", vdc_sense, new)
        assert probe.spin_until(lambda: len(estimates) > n), f"no estimates: {new.tail()}"
        t_first = estimates[n][0]
        timings.append((t_disc - t_start, t_follow - t_start, t_first - t_start))
        assert t_first - t_follow <= RESUME_AFTER_FOLLOWING_S, timings[-1]
        assert probe.spin_until(lambda: len(estimates) >= n + 20)
        assert all(math.isclose(x, rate, rel_tol=1e-6) for _, x in estimates[n:])
        assert sim.alive(), sim.tail()
        return new

    for k in range(1, cycles + 1):
        est = kill_and_restart(est, k)
    rep = freq.report(period_ns)

    def column(i: int) -> str:
        return ", ".join(f"{t[i]:.2f}" for t in timings)

    print(
        f"\nrate_estimator SIGKILL x{cycles}, from each restart: publisher discovered "
        f"[{column(0)}] s, following gyro_sim [{column(1)}] s, first estimate [{column(2)}] s;"
        f" first estimate after following: max {max(t[2] - t[1] for t in timings):+.3f} s; "
        f"gyro_sim {rep.text()}"
    )
    rep.assert_continuous()
    for proc in (sim, est):
        code, _ = proc.stop(signal.SIGINT)
        assert code == 0 and "Traceback" not in "\n".join(proc.lines), proc.tail(10)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_record_sigkill_at_1khz_then_repair_and_replay(tmp_path: Path) -> None:
    """1 kHz data for a minute; `cberb record` SIGKILLed; repair keeps >= 99 % of what it wrote."""
    domain = ru.private_domain(150)
    record_s = 60.0
    gyro = ru.ros_args(
        {"publish_rate": 1000.0, "profile": "sine", "profile_amplitude": 2.0, "seed": 3}
    )
    procs = [
        ru.Proc.console("gyro_sim", gyro, domain, tmp_path),
        ru.Proc.console("rate_estimator", [], domain, tmp_path),
    ]
    bag = tmp_path / "killed"
    rec = ru.Proc.console("cberb", ["record", str(bag)], domain, tmp_path, tag="record")
    try:

        def recording_for(seconds: float) -> bool:
            p = rec.progress()
            return p is not None and p[2] >= 5 and p[0] >= 3 * 1000 * seconds

        rec.wait_for(lambda: recording_for(1.0), "5 topics at 1 kHz recorded")
        rec.wait_for(lambda: recording_for(record_s), f"{record_s} s recorded", 4 * record_s)
        written, flushed, report = ru.kill_recording_and_repair(rec, bag)
    finally:
        for p in procs:
            p.stop()
        rec.stop()
    replayed = ru.replay_cli(bag)
    print(
        f"\nrecord SIGKILL at 1 kHz: written {written}, flushed {flushed}, repaired "
        f"{report['message_count']} ({report['message_count'] / written:.2%}); replay: "
        f"{replayed['samples']} samples, {replayed['valid_samples']} valid"
    )
    assert report["was_damaged"]
    assert report["message_count"] >= 0.99 * written, (report["message_count"], written)
    with BagReader(bag) as reader:
        assert not reader.truncated
    assert not replayed["truncated"] and replayed["samples"] >= 0.2 * written
