"""What both nodes share: QoS, parameter handling, Imu and diagnostics conversion, main()."""

from __future__ import annotations

import inspect
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import (
    PublisherEventCallbacks,
    QoSPublisherMatchedInfo,
    UnsupportedEventTypeError,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _impl
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.task import Future
from sensor_msgs.msg import Imu, Temperature

from ..bags.cdr import StampedRecord
from ..interfaces import (
    AXES,
    HARDWARE_ID,
    NS_PER_S,
    TEMPERATURE,
    THREE_AXES,
    UNMEASURED_VARIANCE,
    VECTOR3_STAMPED,
)
from ..interfaces import IMU as IMU_TYPE
from ..model.errors import CberbError, ParameterError
from ..model.reduced import OperatingPoint
from ..model.thermal import ThermalProperties
from ..sensor.diagnostics import Diagnosis
from ..sensor.errors import build_error_model
from ..sensor.noise import NoiseSettings
from ..sensor.settings import TEMPERATURE_NAMES, temperature_from, thermal_from
from ..sensor.temperature import TemperatureSettings
from ..sensor.three_axis import AxesSetup, axes_setup, check_axes
from ._foreign import refuse_undeclared, warn_foreign_overrides
from ._parameters import (
    NOISE_NAMES,
    OP_NAMES,
    ParamSpec,
    check_vdc_drive,
    coerce,
    descriptor,
    noise_from,
    operating_point_from,
)
from ._startup import quiet, stop_requested
from .errors import StartupError

__all__ = [
    "COMMAND_QOS",
    "INPUT_QOS",
    "SENSOR_QOS",
    "TRUTH_QOS",
    "ConfiguredNode",
    "ImuTemplate",
    "SideTopic",
    "imu_record",
    "temperature_record",
    "vector3_record",
    "run",
    "stamp_from_ns",
    "to_status",
    "until_shutdown",
]

# Sensor topics: a reliable publisher matches both reliable subscribers (the default
# profile) and best-effort ones (SensorDataQoS); a best-effort publisher would leave
# reliable subscribers with nothing. Volatile: no late-joiner replay. Keep-last 100 rather
# than 10: when a simulated clock advances in steps, or a tick runs late, one tick publishes
# a burst of samples (publish_rate / clock rate of them), and a shallow history would drop
# the start of every burst.
SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Inputs: best effort matches publishers of either reliability; deep for the same bursts.
INPUT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
# Commands: only the latest matters, so a late executor never works through a backlog of
# stale ones (that backlog, not the arithmetic, dominated command-to-sample latency).
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
# Truth (input imu or odometry): held, so only the latest matters, as for commands. Best
# effort matches a simulator bridge's publisher of either reliability (ros_gz_bridge's is
# reliable by default, SensorDataQoS ones are best effort).
TRUTH_QOS = COMMAND_QOS
_SPIN_SLICE_S = 0.5
_RCLError = _impl.RCLError


def stamp_from_ns(ns: int) -> Time:
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


class ImuTemplate:
    """A reusable sensor_msgs/Imu following REP 145 for a rate sensor of one or three axes."""

    def __init__(self, frame_id: str, axis: str) -> None:
        self.msg = Imu()
        self.msg.header.frame_id = frame_id
        self.msg.orientation_covariance[0] = -1.0  # orientation not provided
        self.msg.linear_acceleration_covariance[0] = -1.0  # acceleration not provided
        self.axis = axis
        self.index = -1 if axis == THREE_AXES else AXES.index(axis)
        for i in range(3):
            self.msg.angular_velocity_covariance[4 * i] = UNMEASURED_VARIANCE

    def fill_axes(
        self,
        stamp: Time,
        rates_rad_s: tuple[float, float, float],
        variances: tuple[float, float, float],
        frame_id: str | None = None,
    ) -> Imu:
        """All three rates with their own variances (a three-axis unit)."""
        m = self.msg
        m.header.stamp = stamp
        if frame_id is not None:
            m.header.frame_id = frame_id
        av = m.angular_velocity
        av.x, av.y, av.z = rates_rad_s
        cov = m.angular_velocity_covariance
        cov[0], cov[4], cov[8] = variances
        return m

    def fill(
        self, stamp: Time, rate_rad_s: float, variance: float, frame_id: str | None = None
    ) -> Imu:
        m = self.msg
        m.header.stamp = stamp
        if frame_id is not None:
            m.header.frame_id = frame_id
        setattr(m.angular_velocity, self.axis, float(rate_rad_s))
        m.angular_velocity_covariance[4 * self.index] = float(variance)
        return m


class SideTopic:
    """A publisher that publishes only while something subscribes to its topic.

    A publication costs several microseconds even with nobody listening, and a stack that
    reads only ``imu/data_raw`` does not want the side topics. Whether anyone listens is kept
    by the publisher's matched event (no per-sample query); where the middleware has no such
    event, each publication asks for the subscription count instead.
    """

    def __init__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile) -> None:
        self._heard = False
        self._ask = False
        self.pub: Publisher[Any]
        try:
            events = PublisherEventCallbacks(matched=self._on_matched)
            self.pub = node.create_publisher(msg_type, topic, qos, event_callbacks=events)
        except UnsupportedEventTypeError:  # pragma: no cover - middleware without the event
            self.pub = node.create_publisher(msg_type, topic, qos)
            self._ask = True

    def _on_matched(self, info: QoSPublisherMatchedInfo) -> None:
        self._heard = info.current_count > 0

    @property
    def heard(self) -> bool:
        """Something subscribes: build and publish the sample with ``pub`` (else skip both)."""
        return self._heard or (self._ask and self.pub.get_subscription_count() > 0)


def imu_record(frame_id: str, axis: str) -> StampedRecord:
    """``ImuTemplate``'s message kept serialised, for rclpy's raw publish.

    ``fill(stamp_ns, rate, variance)`` for one axis; ``fill(stamp_ns, x, y, z, var_x, var_y,
    var_z)`` for three. The bytes equal ``serialize_message`` of the template so filled
    (test/nodes/test_node_records.py).
    """
    t = ImuTemplate(frame_id, axis)
    i = t.index
    fields = (13, 14, 15, 16, 20, 24) if i < 0 else (13 + i, 16 + 4 * i)
    return StampedRecord(serialize_message(t.msg), IMU_TYPE, 37, fields)


def vector3_record(frame_id: str) -> StampedRecord:
    """A serialised Vector3Stamped: ``fill(stamp_ns, x, y, z)``."""
    msg = Vector3Stamped()
    msg.header.frame_id = frame_id
    return StampedRecord(serialize_message(msg), VECTOR3_STAMPED, 3, (0, 1, 2))


def temperature_record(frame_id: str, variance_c2: float) -> StampedRecord:
    """A serialised Temperature of this variance: ``fill(stamp_ns, celsius)``."""
    msg = Temperature()
    msg.header.frame_id = frame_id
    msg.variance = float(variance_c2)
    return StampedRecord(serialize_message(msg), TEMPERATURE, 2, (0,))


def to_status(diagnosis: Diagnosis, name: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([int(diagnosis.level)]),
        name=name,
        message=diagnosis.message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in diagnosis.values],
    )


def until_shutdown(node: Node, callback: Callable[..., None]) -> Callable[..., None]:
    """``callback``, quiet when the context shuts down under it.

    rclpy's signal handler shuts the context down from another thread: a timer or
    subscription callback already running then fails to publish ("publisher's context is
    invalid"), and the executor would log that as FATAL with a traceback on a clean Ctrl-C.
    Any other error still raises.
    """

    def shutting_down() -> bool:
        return not node.context.ok() or stop_requested()

    # The same arity as ``callback``: executors pass a timer's TimerInfo to a callback that
    # takes an argument.
    if inspect.signature(callback).parameters:

        def guarded_message(msg: Any) -> None:
            try:
                callback(msg)
            except _RCLError:
                if not shutting_down():
                    raise

        return guarded_message

    def guarded() -> None:
        try:
            callback()
        except _RCLError:
            if not shutting_down():
                raise

    return guarded


class ConfiguredNode(Node):
    """A node whose parameters are validated before they are set, then applied.

    The on-set callback is registered before any parameter is declared, so start-up
    overrides go through the same validation as ``ros2 param set``; a refused start-up
    value raises StartupError with the reason.
    """

    def __init__(self, node_name: str, specs: Iterable[ParamSpec], **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._specs = {s.name: s for s in specs}
        self._config: dict[str, Any] = {s.name: s.default for s in self._specs.values()}
        self._pending: tuple[dict[str, Any], set[str], dict[str, Any]] | None = None
        self._live = False
        self._refusal = ""
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._on_post_set)
        self.add_pre_set_parameters_callback(self._on_pre_set)
        for spec in self._specs.values():
            self._refusal = ""
            try:
                self.declare_parameter(spec.name, spec.default, descriptor(spec))
            except InvalidParameterValueException as exc:
                raise StartupError(self._refusal or self._range_refusal(spec, exc)) from None
            except InvalidParameterTypeException as exc:
                raise StartupError(f"{spec.name}: {' '.join(str(exc).split())}") from None
        warn_foreign_overrides(self, self._specs)
        # The parameters are valid together: build what depends on them.
        self.op = operating_point_from(self._config)
        self.noise = noise_from(self._config)
        self.thermal = thermal_from(self._config)
        self.temperature = temperature_from(self._config)
        # The three-axis unit: each gyro's own device and operating point (None: one axis).
        self.axes: AxesSetup | None = None
        try:
            self._check_errors(self.op, self.noise, self.thermal, self.temperature)
            if self._config.get("sensitive_axis") == THREE_AXES:
                self.axes = axes_setup(self._config)
                self._check_axes(self.axes, self.noise, self.temperature)
        except CberbError as exc:
            raise StartupError(" ".join(str(exc).split())) from None

    @property
    def config(self) -> Mapping[str, Any]:
        return self._config

    def _check_errors(
        self,
        op: OperatingPoint,
        noise: NoiseSettings,
        thermal: ThermalProperties,
        temperature: TemperatureSettings,
    ) -> None:
        """The error sources are valid at this point (the carrier amplitudes against the gap)."""
        rate = self._config.get("publish_rate", 200.0)
        build_error_model(op, noise, thermal, temperature, float(rate))

    def _check_axes(
        self, axes: AxesSetup, noise: NoiseSettings, temperature: TemperatureSettings
    ) -> None:
        """Every gyro of the unit runs with these error sources (``_check_errors`` per axis)."""
        rate = self._config.get("publish_rate", 200.0)
        check_axes(axes, noise, self.thermal, temperature, float(rate))

    def _validate_axes(
        self, candidate: Mapping[str, Any], changed: set[str], derived: dict[str, Any]
    ) -> None:
        """A live change to or from xyz is refused; under xyz each gyro is checked."""
        axis, old = candidate.get("sensitive_axis"), self._config.get("sensitive_axis")
        if "sensitive_axis" in changed and THREE_AXES in (axis, old):
            raise ParameterError(
                f"sensitive_axis={axis!r}: a change between one axis and {THREE_AXES} is "
                f"set at start-up (the node runs {old!r}); restart the node with it"
            )
        watched = OP_NAMES | set(NOISE_NAMES) | set(TEMPERATURE_NAMES)
        if axis != THREE_AXES or not changed & watched:
            return
        axes = axes_setup(candidate) if changed & OP_NAMES or self.axes is None else self.axes
        self._check_axes(
            axes, derived.get("noise", self.noise), derived.get("temperature", self.temperature)
        )
        derived["axes"] = axes

    # Hooks for subclasses ------------------------------------------------------------------
    def _validate_extra(self, candidate: Mapping[str, Any], changed: set[str]) -> dict[str, Any]:
        """Validate node-specific values; return derived objects for ``_apply``."""
        return {}

    def _apply(self, changed: set[str], derived: Mapping[str, Any]) -> None:
        """Apply validated changes to a running node."""

    def _range_refusal(self, spec: ParamSpec, exc: Exception) -> str:
        """The reason for a start-up value that rclpy refused before our callback saw it.

        rclpy applies a descriptor's floating-point range to a DOUBLE value itself and
        gives no reason our callback could record; the setting's own check gives it.
        """
        override = self._parameter_overrides.get(spec.name)
        if override is not None:
            try:
                coerce(spec, override)
            except ParameterError as refused:
                return " ".join(str(refused).split())
        return f"{spec.name}: {' '.join(str(exc).split())}"

    # Callbacks -----------------------------------------------------------------------------
    def _on_pre_set(self, params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        """A live set of a name this node lacks: refused naming it (rclpy's reason lists none)."""
        refuse_undeclared(self, params)
        return params

    def _on_set(self, params: list[Parameter[Any]]) -> SetParametersResult:
        ours = [p for p in params if p.name in self._specs]
        if not ours:
            return SetParametersResult(successful=True)
        try:
            candidate = dict(self._config)
            for p in ours:
                candidate[p.name] = coerce(self._specs[p.name], p)
            changed = {n for n in candidate if candidate[n] != self._config[n]}
            requested = {p.name for p in ours}
            derived: dict[str, Any] = {}
            # At start-up the biases are checked once the last of them is declared, so that
            # a device override is never judged against a default bias.
            check_op = (changed & OP_NAMES) if self._live else ("vdc_drive" in requested)
            if check_op:
                derived["op"] = operating_point_from(candidate)
                check_vdc_drive(candidate, changed, requested, live=self._live)
            if changed & set(NOISE_NAMES):
                derived["noise"] = noise_from(candidate)
            if changed & set(TEMPERATURE_NAMES):
                derived["temperature"] = temperature_from(candidate)
            if self._live and changed & (OP_NAMES | set(NOISE_NAMES) | set(TEMPERATURE_NAMES)):
                self._check_errors(
                    derived.get("op", self.op),
                    derived.get("noise", self.noise),
                    self.thermal,
                    derived.get("temperature", self.temperature),
                )
            if self._live:
                self._validate_axes(candidate, changed, derived)
            derived.update(self._validate_extra(candidate, changed))
        except (CberbError, ValueError) as exc:
            self._refusal = " ".join(str(exc).split())
            return SetParametersResult(successful=False, reason=self._refusal)
        self._pending = (candidate, changed, derived)
        return SetParametersResult(successful=True)

    def _on_post_set(self, params: list[Parameter[Any]]) -> None:
        if self._pending is None:
            return
        candidate, changed, derived = self._pending
        self._pending = None
        self._config = candidate
        if not self._live or not changed:
            return
        if "op" in derived:
            self.op = derived["op"]
        if "noise" in derived:
            self.noise = derived["noise"]
        if "temperature" in derived:
            self.temperature = derived["temperature"]
        if "axes" in derived:
            self.axes = derived["axes"]
        self._apply(changed, derived)


def _make_executor() -> Any:
    """EventsExecutor where this rclpy has it (half the CPU per callback), else single-threaded.

    Measured in bench/bench_nodes.py: 189 us against 414 us of executor work per callback.
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # pragma: no cover - older rclpy
        return SingleThreadedExecutor()
    return EventsExecutor()


def _spin(executor: Any, node: Node) -> None:
    """Spin until shutdown. A never-done future with a finite timeout, in a loop: this
    rclpy's ``EventsExecutor.spin()`` (and an untimed future) busy-waits a whole core."""
    future: Future = Future()
    while rclpy.ok(context=node.context) and not stop_requested():
        executor.spin_until_future_complete(future, timeout_sec=_SPIN_SLICE_S)


def run(factory: Callable[[], Node], args: list[str] | None, prog: str) -> int:
    """Init, spin until Ctrl-C / SIGTERM, shut down; exit code 2 on a refused start-up value."""
    try:
        rclpy.init(args=args)
    except Exception as exc:  # a malformed --ros-args: rclpy's own error, on one line
        print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    quiet()
    node: Node | None = None
    try:
        try:
            node = factory()
        except CberbError as exc:
            print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        except _RCLError:
            if stop_requested() or not rclpy.ok():
                return 0  # stopped while starting
            raise
        executor = _make_executor()
        executor.add_node(node)
        try:
            if not stop_requested():
                _spin(executor, node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except _RCLError:
            # A signal shuts the context down under a running callback, whose next publish
            # then fails: that is the shutdown, not an error. Anything else is.
            if rclpy.ok(context=node.context):
                raise
        finally:
            executor.shutdown(timeout_sec=1.0)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
