"""What the robot-stack nodes share: declared, validated parameters and Imu conversions."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Quaternion, Vector3
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from ..interfaces import NS_PER_S, status_name
from ..model.errors import CberbError
from ..sensor.diagnostics import Diagnosis, DiagnosticLevel
from ..sensor.settings import Setting
from ._foreign import refuse_undeclared, warn_foreign_overrides
from ._parameters import coerce, descriptor
from .errors import StartupError

__all__ = [
    "CountsDiagnostics",
    "SettingsNode",
    "quaternion_of",
    "set_quaternion",
    "set_vector",
    "stamp_ns_of",
    "unmeasured",
    "vector_of",
]


class SettingsNode(Node):
    """A node that declares its settings with descriptors and validates them before set.

    The on-set callback is registered before any parameter is declared, so start-up
    overrides are checked too; a refused start-up value raises StartupError with the reason.
    """

    def __init__(self, node_name: str, settings: Iterable[Setting], **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._specs = {s.name: s for s in settings}
        self._config: dict[str, Any] = {s.name: s.default for s in self._specs.values()}
        self._refusal = ""
        self.add_on_set_parameters_callback(self._on_set)
        self.add_pre_set_parameters_callback(self._on_pre_set)
        for spec in self._specs.values():
            self._refusal = ""
            try:
                self.declare_parameter(spec.name, spec.default, descriptor(spec))
            except InvalidParameterValueException as exc:
                raise StartupError(self._refusal or self._explain(spec, exc)) from None
            except InvalidParameterTypeException as exc:
                raise StartupError(f"{spec.name}: {' '.join(str(exc).split())}") from None
        warn_foreign_overrides(self, self._specs)

    def _on_pre_set(self, params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        refuse_undeclared(self, params)
        return params

    def _explain(self, spec: Setting, exc: Exception) -> str:
        """The project's message for a start-up value rclpy's descriptor check refused."""
        # rclpy checks the descriptor's range before the on-set callback runs; the override
        # itself gives the value (rclpy keeps the overrides in this attribute).
        override = getattr(self, "_parameter_overrides", {}).get(spec.name)
        if override is not None:
            try:
                coerce(spec, override)
            except (CberbError, ValueError) as err:
                return " ".join(str(err).split())
        return f"{spec.name}: {' '.join(str(exc).split())}"

    @property
    def config(self) -> Mapping[str, Any]:
        return self._config

    def _on_set(self, params: list[Parameter[Any]]) -> SetParametersResult:
        ours = [p for p in params if p.name in self._specs]
        try:
            values = {p.name: coerce(self._specs[p.name], p) for p in ours}
        except (CberbError, ValueError) as exc:
            self._refusal = " ".join(str(exc).split())
            return SetParametersResult(successful=False, reason=self._refusal)
        self._config.update(values)
        return SetParametersResult(successful=True)


class CountsDiagnostics:
    """A node's counters on ``/diagnostics`` at 1 Hz: WARN while a problem counter grows.

    Args:
        node: the node that publishes.
        what: the status name's suffix (after the node's fully-qualified name).
        counts: the node's live counters (read at every report).
        problems: the counters whose growth since the last report is a WARN.
    """

    def __init__(
        self, node: Node, what: str, counts: Mapping[str, int], problems: Iterable[str]
    ) -> None:
        from ._common import to_status

        self._node = node
        self._counts = counts
        self._problems = tuple(problems)
        self._last = dict(counts)
        self._name = status_name(node.get_fully_qualified_name(), what)
        self._to_status = to_status
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(1.0, self.publish)

    def diagnosis(self) -> Diagnosis:
        """The counters now, and which problem counters grew since the last report."""
        grew = [k for k in self._problems if self._counts[k] > self._last.get(k, 0)]
        self._last = dict(self._counts)
        message = "ok" if not grew else "since the last report: more " + ", ".join(grew)
        level = DiagnosticLevel.WARN if grew else DiagnosticLevel.OK
        values = tuple((k, str(v)) for k, v in self._counts.items())
        return Diagnosis(level, message, "", values)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [self._to_status(self.diagnosis(), self._name)]
        self._pub.publish(msg)


def stamp_ns_of(msg: Any) -> int:
    return int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)


def vector_of(v: Vector3) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def quaternion_of(q: Quaternion) -> np.ndarray:
    """A geometry_msgs Quaternion as [w, x, y, z]."""
    return np.array([q.w, q.x, q.y, q.z], dtype=float)


def set_vector(v: Vector3, values: Any) -> None:
    v.x, v.y, v.z = (float(values[0]), float(values[1]), float(values[2]))


def set_quaternion(q: Quaternion, wxyz: Any) -> None:
    q.w, q.x, q.y, q.z = (float(wxyz[0]), float(wxyz[1]), float(wxyz[2]), float(wxyz[3]))


def unmeasured(msg: Imu, *, orientation: bool, acceleration: bool) -> None:
    """REP 145: element 0 of a covariance at -1 marks that field as not provided."""
    if orientation:
        msg.orientation_covariance[0] = -1.0
    if acceleration:
        msg.linear_acceleration_covariance[0] = -1.0
