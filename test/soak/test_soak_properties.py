"""Property-based tests of the node side: parameter validation through the nodes' own code.

test/properties/test_property_inputs.py covers the CLI, the device parameters and the
inversion; test/sensor/test_sensor_properties.py the per-sample sensor path (no rclpy).
Here: random parameter values of random types through the nodes' validators (``coerce``,
the operating point, and the nodes' own on-set path, called as the set_parameters service
calls it). Nothing escapes as an exception other than a refusal with a reason; the node's
output stays finite.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

rclpy = pytest.importorskip("rclpy")

import _rosutil as ru  # noqa: E402
from rclpy.exceptions import ParameterNotDeclaredException  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cberb_ros.model import CberbError, DeviceParameters  # noqa: E402
from cberb_ros.model.errors import ParameterError  # noqa: E402
from cberb_ros.nodes import _gyro_sim_node, _rate_estimator_node  # noqa: E402
from cberb_ros.nodes._parameters import (  # noqa: E402
    ParamSpec,
    check_vdc_drive,
    coerce,
    operating_point_from,
    specs,
)
from cberb_ros.sensor import build_operating_point  # noqa: E402
from cberb_ros.sensor.settings import ESTIMATOR, GYRO_SIM  # noqa: E402

pytestmark = pytest.mark.ros

GYRO_SPECS = {s.name: s for s in specs(GYRO_SIM)}
ESTIMATOR_SPECS = {s.name: s for s in specs(ESTIMATOR)}
ALL_SPECS = {**GYRO_SPECS, **ESTIMATOR_SPECS}
DEVICE = DeviceParameters()
MATCHED = build_operating_point(DEVICE, vdc_drive=10.0, vdc_sense=5.0, mode_match=True)
PULL_IN_SENSE_V = MATCHED.sense.pull_in_v
PULL_IN_DRIVE_V = MATCHED.drive.pull_in_v
INT64 = 2**63 - 1

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e300, 1.7976931348623157e308]),
    st.floats(min_value=-50.0, max_value=50.0),
)
# What a SetParameters request can carry (ParameterValue): int64, double, string, bool, arrays,
# or nothing. Strings exclude surrogates and NUL, which no ROS string can hold.
ros_text = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
    max_size=12,
)
values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-INT64 - 1, max_value=INT64),
    st.integers(min_value=-100, max_value=20_000),
    floats,
    ros_text,
    st.sampled_from(["x", "y", "z", "sine", "none", "ramp", "true", "nan", "imu_link"]),
    st.lists(st.integers(min_value=-(2**31), max_value=2**31), max_size=3),
    st.lists(floats, max_size=3),
    st.lists(floats, min_size=6, max_size=6),  # a double_array's length
    st.lists(st.floats(min_value=-0.2, max_value=0.2), min_size=6, max_size=6),
    st.lists(st.booleans(), max_size=3),
    st.lists(ros_text, max_size=3),
)


def _as_from_service(name: str, value: Any) -> Parameter[Any]:
    """The Parameter the node sees after a round trip through a ParameterValue message."""
    return Parameter.from_parameter_msg(Parameter(name, value=value).to_parameter_msg())


def _satisfies(spec: ParamSpec, v: Any) -> bool:
    if spec.kind == "double":
        if not (isinstance(v, float) and math.isfinite(v)):
            return False
        if spec.low is not None and (v <= spec.low if spec.low_open else v < spec.low):
            return False
        return spec.high is None or v <= spec.high
    if spec.kind == "integer":
        return isinstance(v, int) and not isinstance(v, bool) and spec.low <= v <= spec.high  # type: ignore[operator]
    if spec.kind == "bool":
        return isinstance(v, bool)
    if spec.kind == "double_array":
        scalar = dataclasses.replace(spec, default=0.0)
        return (
            isinstance(v, tuple)
            and len(v) == spec.length
            and all(_satisfies(scalar, float(x)) for x in v)
        )
    return isinstance(v, str) and (not spec.choices or v in spec.choices)


@settings(max_examples=3000, deadline=None)
@given(name=st.sampled_from(sorted(ALL_SPECS)), value=values)
def test_coerce_returns_a_valid_value_or_refuses_with_a_reason(name: str, value: Any) -> None:
    spec = ALL_SPECS[name]
    try:
        out = coerce(spec, _as_from_service(name, value))
    except ParameterError as exc:
        reason = str(exc)
        assert reason.strip() and name in reason, reason
        return
    assert _satisfies(spec, out), (name, value, out)


@settings(max_examples=400, deadline=None)
@given(
    vdc_sense=floats,
    vdc_drive=floats,
    mode_match=st.booleans(),
    requested=st.sampled_from([("vdc_sense",), ("vdc_drive",), ("vdc_drive", "mode_match")]),
)
def test_bias_validation_refuses_with_a_reason(
    vdc_sense: float, vdc_drive: float, mode_match: bool, requested: tuple[str, ...]
) -> None:
    config = {s.name: s.default for s in GYRO_SPECS.values()}
    config.update(vdc_sense=vdc_sense, vdc_drive=vdc_drive, mode_match=mode_match)
    try:
        op = operating_point_from(config)
        check_vdc_drive(config, set(requested), set(requested))
    except CberbError as exc:
        reason = " ".join(str(exc).split())
        assert isinstance(exc, ValueError) and reason
        biases = (vdc_sense, vdc_drive)
        drive_used = not mode_match or "vdc_drive" in requested
        beyond = vdc_sense >= PULL_IN_SENSE_V or (drive_used and vdc_drive >= PULL_IN_DRIVE_V)
        if beyond and all(math.isfinite(v) and v >= 0 for v in biases):
            assert "pull-in" in reason, reason
        return
    assert 0.0 <= op.vdc_sense < PULL_IN_SENSE_V and 0.0 <= op.vdc_drive < PULL_IN_DRIVE_V
    # A drive bias alone under mode_match would have no effect: never accepted.
    assert not (mode_match and requested == ("vdc_drive",))


# ---------------------------------------------------------------------------------------------
# The nodes' whole on-set path (rclpy's descriptor checks, then the node's own validation, then
# the live re-configuration), driven the way the parameter service drives it. The node is not
# spun: each example then produces one sample through the node's per-sample code.
_serial = itertools.count()


@pytest.fixture(scope="module")
def nodes() -> Iterator[dict[str, Any]]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ru.base_domain())
    ns = f"/cberb_prop_{next(_serial)}_{id(ctx)}"
    made = {
        "gyro_sim": _gyro_sim_node.GyroSimNode(context=ctx, namespace=ns),
        "rate_estimator": _rate_estimator_node.RateEstimatorNode(
            context=ctx,
            namespace=ns,
            parameter_overrides=[Parameter("follow_simulator", value=False)],
        ),
    }
    try:
        yield made
    finally:
        for node in made.values():
            node.destroy_node()
        ctx.try_shutdown()


_stamp = itertools.count(1_700_000_000_000_000_000, 1_000_000_007)


@settings(
    max_examples=1500,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    which=st.sampled_from(["gyro_sim", "rate_estimator"]),
    name=st.sampled_from([*sorted(ALL_SPECS), "bogus", "use_sim_time"]),
    value=values,
)
def test_node_parameter_service_path_never_escapes(
    nodes: dict[str, Any], which: str, name: str, value: Any
) -> None:
    node = nodes[which]
    param = _as_from_service(name, value)
    try:  # what rclpy's ParameterService does with each parameter of a request
        result = node.set_parameters_atomically([param])
    except ParameterNotDeclaredException as exc:
        assert name not in (GYRO_SPECS if which == "gyro_sim" else ESTIMATOR_SPECS)
        assert str(exc).strip()
        return
    if not result.successful:
        assert result.reason.strip(), (name, value)
    elif name in node.config:
        assert _satisfies(node._specs[name], node.config[name]), (name, node.config[name])
    # The node still produces finite output at its current settings.
    if which == "gyro_sim":
        for _ in range(2):
            stamp = next(_stamp)
            rate = node._rate_at(stamp)
            assert math.isfinite(rate), (node.config, rate)
            node._publish_sample(stamp)
            s = node._last
            assert all(math.isfinite(x) for x in s[:-1]), s
    else:
        assert math.isfinite(node._estimator.zero_rate_split_hz)
