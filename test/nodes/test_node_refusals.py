"""Start-up and live values the nodes refuse or warn about: each answer names the value.

The console scripts run as a user runs them; the live set goes through the real parameter
service of a node in a private context.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

from _rosutil import Probe, Proc, base_domain, child_env, script  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cberb_ros.nodes.gyro_sim import GyroSimNode  # noqa: E402

pytestmark = pytest.mark.ros

_serial = itertools.count()


def _startup(name: str, *ros_args: str) -> tuple[int, str]:
    run = subprocess.run(
        [script(name), "--ros-args", *ros_args],
        env=child_env(base_domain()),
        capture_output=True,
        timeout=60,
    )
    return run.returncode, run.stderr.decode().strip()


@pytest.mark.parametrize(
    ("name", "decimal", "integer", "words"),
    [
        ("gyro_sim", "device_spread:=0.3", "device_spread:=1", "device_spread"),
        ("gyro_sim", "publish_rate:=-5.0", "publish_rate:=-5", "publish_rate"),
        ("gyro_sim", "temperature_k:=2000.0", "temperature_k:=2000", "temperature_k"),
        ("rate_estimator", "device_spread:=0.5", "device_spread:=1", "device_spread"),
    ],
)
def test_decimal_out_of_range_gives_the_reason_the_integer_gives(
    name: str, decimal: str, integer: str, words: str
) -> None:
    code, err = _startup(name, "-p", decimal)
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    prefix = f"{name}: error: "
    assert err.startswith(prefix) and words in err and "allowed" in err, err
    # The same rule as the integer form: the text after the value is the same.
    int_code, int_err = _startup(name, "-p", integer)
    assert int_code == 2, int_err
    assert err.partition("allowed:")[2] == int_err.partition("allowed:")[2], (err, int_err)


@pytest.mark.parametrize("value", ["1bad", "a b", ""])
def test_invalid_simulator_node_is_one_line(value: str) -> None:
    code, err = _startup("rate_estimator", "-p", f"simulator_node:={value!r}")
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith("rate_estimator: error: simulator_node=") and "allowed" in err, err


def test_unknown_startup_parameter_is_warned_about(tmp_path: Path) -> None:
    ns = f"/cberb_refusals_{os.getpid()}_{next(_serial)}"
    args = ["--ros-args", "-r", f"__ns:={ns}", "-p", "no_such:=1", "-p", "publish_rat:=100"]
    proc = Proc.console("gyro_sim", args, base_domain(), tmp_path)
    try:
        proc.wait_for(lambda: any("no_such" in line for line in proc.lines), "a warning")
    finally:
        code, _ = proc.stop(signal.SIGINT)
    warning = next(line for line in proc.lines if "no_such" in line)
    assert "WARN" in warning and "publish_rat (did you mean publish_rate" in warning, warning
    assert code == 0, proc.tail()


def test_live_set_of_undeclared_parameter_names_it() -> None:
    ns = f"/cberb_refusals_{os.getpid()}_{next(_serial)}"
    with Probe(base_domain(), namespace=ns) as probe:
        probe.add(GyroSimNode(**probe.node_kwargs({})))
        req = SetParameters.Request(
            parameters=[Parameter("vdc_sens", value=8.0).to_parameter_msg()]
        )
        (result,) = probe.call_once(SetParameters, f"{ns}/gyro_sim/set_parameters", req).results
    assert not result.successful
    assert "vdc_sens" in result.reason and "did you mean vdc_sense" in result.reason, result
    assert "[]" not in result.reason
