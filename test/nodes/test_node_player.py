"""The player node in process: the bag's parameters it declares, and what rate_estimator,
following it, makes of the read-only ones it cannot copy (``simulator_mismatch``)."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cberb_ros.bags.config import GyroConfig  # noqa: E402
from cberb_ros.bags.simulate import simulate_bag  # noqa: E402
from cberb_ros.interfaces import ESTIMATOR_STATUS_SUFFIX, status_name  # noqa: E402
from cberb_ros.nodes.player import PlayerNode, load_playback  # noqa: E402
from cberb_ros.nodes.rate_estimator import RateEstimatorNode  # noqa: E402

pytestmark = pytest.mark.ros

# The bag's device and quality factor differ from the defaults; its seed too, which a
# one-axis estimator does not use.
BAG = {"youngs_modulus": 150e9, "quality_factor": 5000.0, "seed": 5}


def _domain() -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    base = int(env) if env else 60
    return (base + 140) % 230  # apart from the node tests' base domain and the bag tests'


@pytest.fixture
def player_bag(tmp_path: Path) -> Path:
    config = GyroConfig.from_parameters(BAG, source="simulate")
    simulate_bag(tmp_path / "one", config, duration_s=0.2)
    return tmp_path / "one"


@pytest.fixture
def context() -> Iterator[Any]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=_domain())
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def _estimator(ctx: Any, name: str, **params: Any) -> RateEstimatorNode:
    overrides = [Parameter("simulator_node", value="/cberb_player")]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RateEstimatorNode(
        context=ctx, parameter_overrides=overrides, cli_args=["--ros-args", "-r", f"__node:={name}"]
    )


def test_estimator_reports_the_read_only_settings_it_differs_in(
    player_bag: Path, context: Any
) -> None:
    player = PlayerNode(load_playback(player_bag), clock=False, context=context)
    assert player.get_parameter("youngs_modulus").value == 150e9
    assert player.get_parameter("quality_factor").value == 5000.0
    plain = _estimator(context, "plain_estimator")
    same = _estimator(context, "same_estimator", youngs_modulus=150e9, quality_factor=5000)
    probe = Node("probe", context=context)
    ex = SingleThreadedExecutor(context=context)
    for n in (player, plain, same, probe):
        ex.add_node(n)
    seen: dict[str, dict[str, str]] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for s in msg.status:
            seen[s.name] = {kv.key: kv.value for kv in s.values}

    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    names = [
        status_name(f"/{n}", ESTIMATOR_STATUS_SUFFIX) for n in ("plain_estimator", "same_estimator")
    ]
    deadline = time.monotonic() + 15.0
    try:
        while time.monotonic() < deadline and not all(
            seen.get(n, {}).get("synced_with_simulator") == "true" for n in names
        ):
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown(timeout_sec=1.0)
        for n in (player, plain, same, probe):
            n.destroy_node()
    assert all(n in seen for n in names), sorted(seen)
    # Schema order; no seed: one axis draws no devices from it.
    assert seen[names[0]]["simulator_mismatch"] == "youngs_modulus,quality_factor"
    assert seen[names[0]]["synced_with_simulator"] == "true"
    assert seen[names[1]]["simulator_mismatch"] == "none"
    assert seen[names[1]]["synced_with_simulator"] == "true"


def test_argument_text_is_read_back_by_rclpy_as_the_same_value() -> None:
    """A float keeps its point (``-p x:=1e-05`` would be read as a string), an integer stays
    one; rclpy's own parser of ``-p`` values reads each back as the value."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import get_parameter_value, parameter_value_to_python

    from cberb_ros.nodes._parameters import argument_text

    assert get_parameter_value("1e-05").type == ParameterType.PARAMETER_STRING
    for value in (1e-05, 2.5e-7, 150e9, 0.002, -3.0, 11, True, "xyz"):
        parsed = get_parameter_value(argument_text(value))
        got = parameter_value_to_python(parsed)
        assert got == value and type(got) is type(value), (value, argument_text(value))
    array = get_parameter_value(argument_text((1e-05, 0.0, -2.0)))
    assert array.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(array.double_array_value) == [1e-05, 0.0, -2.0]
