"""gyro_sim and rate_estimator as separate processes, started through their console scripts."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

pytestmark = pytest.mark.ros

DEADLINE_S = 30.0  # discovery between processes takes 2-3 s; allow for a loaded machine


def _domain() -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "")
    return int(env) if env.strip() else 101 + os.getpid() % 100


DOMAIN = _domain()


def _command(script: str, module: str) -> list[str]:
    """The console script from PATH or the venv; ``python -m`` only until it is installed."""
    found = shutil.which(script) or shutil.which(script, path=str(Path(sys.executable).parent))
    return [found] if found else [sys.executable, "-m", module]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(DOMAIN)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start(script: str, module: str, *ros_args: str, log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [*_command(script, module), "--ros-args", *ros_args],
        env=_env(),
        stdout=open(log.with_suffix(".out"), "wb"),
        stderr=open(log.with_suffix(".err"), "wb"),
    )


@pytest.fixture
def probe() -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = Node("subprocess_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()


def _spin_until(ex: SingleThreadedExecutor, pred: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        ex.spin_once(timeout_sec=0.02)
    return pred()


def _call(node: Node, ex: SingleThreadedExecutor, srv: Any, name: str, req: Any) -> Any:
    client = node.create_client(srv, name)
    assert _spin_until(ex, client.service_is_ready, DEADLINE_S), f"{name} never appeared"
    fut = client.call_async(req)
    assert _spin_until(ex, fut.done, DEADLINE_S), f"{name} did not answer"
    node.destroy_client(client)
    return fut.result()


def _get(node: Node, ex: SingleThreadedExecutor, target: str, name: str) -> Any:
    res = _call(
        node, ex, GetParameters, f"{target}/get_parameters", GetParameters.Request(names=[name])
    )
    return Parameter.from_parameter_msg(ParameterMsg(name=name, value=res.values[0])).value


def test_console_scripts_talk_follow_and_exit_cleanly(
    probe: tuple[Node, SingleThreadedExecutor], tmp_path: Path
) -> None:
    node, ex = probe
    ns = f"/cberb_sub_{os.getpid()}"
    sim = _start(
        "gyro_sim",
        "cberb_ros.nodes.gyro_sim",
        "-r",
        f"__ns:={ns}",
        "-p",
        "noise:=false",
        "-p",
        "publish_rate:=200",  # an integer on purpose
        "-p",
        "profile:=constant",
        "-p",
        "profile_amplitude:=2.0",
        log=tmp_path / "gyro_sim",
    )
    est = _start(
        "rate_estimator",
        "cberb_ros.nodes.rate_estimator",
        "-r",
        f"__ns:={ns}",
        "-p",
        f"simulator_node:={ns}/gyro_sim",
        log=tmp_path / "rate_estimator",
    )
    procs = (sim, est)
    try:
        imu: list[Imu] = []
        rates: list[Imu] = []
        node.create_subscription(Imu, f"{ns}/imu/data_raw", imu.append, qos_profile_sensor_data)
        node.create_subscription(Imu, f"{ns}/rate_estimate", rates.append, 10)
        assert _spin_until(ex, lambda: len(imu) >= 5 and len(rates) >= 5, DEADLINE_S), (
            f"no data: {len(imu)} imu, {len(rates)} estimates; "
            + (tmp_path / "gyro_sim.err").read_text()
            + (tmp_path / "rate_estimator.err").read_text()
        )
        assert all(math.isclose(m.angular_velocity.x, 2.0, rel_tol=0.01) for m in imu[-5:])
        assert all(math.isclose(m.angular_velocity.x, 2.0, rel_tol=0.01) for m in rates[-5:])

        # A bias change on the simulator, followed by the estimator in the other process.
        req = SetParameters.Request(parameters=[Parameter("vdc_sense", value=7).to_parameter_msg()])
        res = _call(node, ex, SetParameters, f"{ns}/gyro_sim/set_parameters", req)
        assert res.results[0].successful, res.results[0].reason
        req = SetParameters.Request(
            parameters=[Parameter("vdc_sense", value=50.0).to_parameter_msg()]
        )
        res = _call(node, ex, SetParameters, f"{ns}/gyro_sim/set_parameters", req)
        assert not res.results[0].successful and "pull-in" in res.results[0].reason
        deadline = time.monotonic() + DEADLINE_S
        while _get(node, ex, f"{ns}/rate_estimator", "vdc_sense") != 7:
            assert time.monotonic() < deadline, "rate_estimator did not follow vdc_sense"
            _spin_until(ex, lambda: False, 0.2)
        n = len(rates)
        assert _spin_until(ex, lambda: len(rates) >= n + 20, DEADLINE_S)
        assert all(math.isclose(m.angular_velocity.x, 2.0, rel_tol=0.01) for m in rates[n:])
    finally:
        sim.send_signal(signal.SIGINT)
        est.send_signal(signal.SIGTERM)
        codes = []
        for p in procs:
            try:
                codes.append(p.wait(timeout=15))
            except subprocess.TimeoutExpired:
                p.kill()
                codes.append(p.wait())
    for name, code in zip(("gyro_sim", "rate_estimator"), codes, strict=True):
        err = (tmp_path / f"{name}.err").read_text()
        assert code == 0, f"{name} exited {code}: {err}"
        assert "Traceback" not in err, err


@pytest.mark.parametrize(
    ("script", "module", "args", "words"),
    [
        ("gyro_sim", "cberb_ros.nodes.gyro_sim", ["-p", "vdc_sense:=40.0"], "pull-in"),
        ("gyro_sim", "cberb_ros.nodes.gyro_sim", ["-p", "publish_rate:=-5"], "publish_rate"),
        ("gyro_sim", "cberb_ros.nodes.gyro_sim", ["-p", "mode_match:=maybe"], "mode_match"),
        (
            "rate_estimator",
            "cberb_ros.nodes.rate_estimator",
            ["-p", "youngs_modulus:=-1.0"],
            "youngs_modulus",
        ),
        (
            "rate_estimator",
            "cberb_ros.nodes.rate_estimator",
            ["-p", "mode_match:=false", "-p", "vdc_drive:=.nan"],
            "not finite",
        ),
    ],
)
def test_bad_startup_parameter_exits_2_with_one_line(
    script: str, module: str, args: list[str], words: str
) -> None:
    run = subprocess.run(
        [*_command(script, module), "--ros-args", *args],
        env=_env(),
        capture_output=True,
        timeout=60,
    )
    err = run.stderr.decode().strip()
    assert run.returncode == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"{script}: error:") and words in err, err
