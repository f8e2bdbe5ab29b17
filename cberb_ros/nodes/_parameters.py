"""ROS views of the sensor's settings: parameter descriptors and on-set coercion.

The settings themselves (name, unit, range, default, live) are described once, ROS-free, in
``cberb_ros.sensor.settings``; this module only turns them into ``ParameterDescriptor``s and
turns a set ``Parameter`` into a checked value. Numeric parameters use dynamic typing so
that integers are accepted as well as doubles (``-p publish_rate:=200``); the on-set
callback checks type and range itself, because rclpy applies a floating-point range only to
DOUBLE values.
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import NameValidationException
from rclpy.parameter import Parameter
from rclpy.validate_full_topic_name import validate_full_topic_name

from ..model.errors import ParameterError
from ..sensor.settings import (
    BIAS_NAMES,
    DEVICE_NAMES,
    FOLLOWED_NAMES,
    NOISE_NAMES,
    OP_NAMES,
    PROFILE_NAMES,
    Setting,
    Value,
    check_vdc_drive,
    device_from,
    for_node,
    noise_from,
    operating_point_from,
    profile_from,
)

__all__ = [
    "BIAS_NAMES",
    "DEVICE_NAMES",
    "FOLLOWED_NAMES",
    "NOISE_NAMES",
    "OP_NAMES",
    "PROFILE_NAMES",
    "ParamSpec",
    "argument_text",
    "check_vdc_drive",
    "coerce",
    "descriptor",
    "device_from",
    "noise_from",
    "operating_point_from",
    "profile_from",
    "resolve_node_name",
    "specs",
]

ParamSpec = Setting
"""A declared parameter is a setting of the sensor."""


def specs(node: str) -> list[Setting]:
    """The parameters ``node`` declares, in declaration order."""
    return list(for_node(node))


def descriptor(spec: Setting) -> ParameterDescriptor:
    """Descriptor: description with unit and range, read-only flag, dynamic typing for numbers."""
    d = ParameterDescriptor(description=spec.describe(), read_only=spec.read_only)
    if spec.kind == "double":
        d.dynamic_typing = True  # integers are accepted too; coerce() checks the type
        if spec.low is not None and spec.high is not None:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
        bounds = spec.bounds_text()
        d.additional_constraints = "double or integer" + (f", {bounds}" if bounds else "")
    elif spec.kind == "integer" and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.kind == "double_array":
        bounds = spec.bounds_text()
        d.additional_constraints = f"{spec.length} doubles" + (f", each {bounds}" if bounds else "")
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    return d


def argument_text(value: Value) -> str:
    """A value as the text of a ``--ros-args -p name:=value`` argument.

    The argument is read as YAML, where ``1e-05`` is a string: a float keeps its point
    (``1.0e-05``). Booleans are ``true``/``false``, arrays ``[a, b]``.
    """
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple | list):
        return "[" + ", ".join(argument_text(v) for v in value) + "]"
    text = repr(value) if isinstance(value, float) else str(value)
    if isinstance(value, float) and "." not in text and "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


_ROS_TYPES = {
    "double": ((Parameter.Type.DOUBLE, Parameter.Type.INTEGER), "a double or an integer"),
    "bool": ((Parameter.Type.BOOL,), "true or false"),
    "integer": ((Parameter.Type.INTEGER,), "an integer"),
    "string": ((Parameter.Type.STRING,), "a string"),
    "double_array": (
        (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY),
        "an array of doubles",
    ),
}


def coerce(spec: Setting, param: Parameter[Any]) -> Value:
    """The parameter's value as the setting's Python type, or ParameterError with the reason."""
    types, allowed = _ROS_TYPES[spec.kind]
    if param.type_ not in types:
        unit = f" in {spec.unit}" if spec.unit and spec.kind == "double" else ""
        raise ParameterError(
            f"{spec.name}={param.value!r} has type {param.type_.name}; allowed: {allowed}{unit}"
        )
    value = param.value
    if spec.kind == "double_array":
        value = [float(v) for v in value]
    elif spec.kind == "double":
        value = float(value)
    elif spec.kind == "integer":
        value = int(value)
    return spec.check(value)


def resolve_node_name(setting: str, name: str, namespace: str) -> str:
    """Fully-qualified node name: absolute as given, relative under ``namespace``.

    ParameterError names the setting and the rule where the result is no valid ROS name
    (rclpy would raise its own exception, with a traceback, on the first client made with it).
    """
    resolved = (
        "/" + name.strip("/")
        if name.startswith("/")
        else (namespace.rstrip("/") + "/" + name.strip("/"))
    )
    try:
        # Its services are what the node calls: the name must make a valid service name.
        validate_full_topic_name(resolved + "/get_parameters", is_service=True)
    except NameValidationException as exc:
        why = str(exc).splitlines()[0].partition(": ")[2].rstrip(":") or "invalid"
        raise ParameterError(
            f"{setting}={name!r} is not a valid node name ({why}); allowed: a ROS node name, "
            "relative or absolute, of letters, digits and underscores, each part not "
            "starting with a digit"
        ) from None
    return resolved
