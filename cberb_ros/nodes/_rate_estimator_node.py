"""The rate_estimator node: spin rate from measured modal frequencies, as a sensor_msgs/Imu.

Subscribes ``modal_frequencies`` (x lower Hz, y upper Hz, z whirl sign), publishes
``rate_estimate`` with the same header. With ``follow_simulator`` it copies a running
gyro_sim's live bias and noise parameters (start-up query, then ``/parameter_events``), so
both invert at the same operating point. With ``sensitive_axis`` xyz (and the simulator's
``seed`` and ``device_spread``, so that it draws the same three devices) it subscribes
``modal_frequencies/x``, ``/y``, ``/z``, inverts each with its own gyro's operating point and
publishes the three rates of a stamp in one Imu. The read-only settings it cannot copy (the
device, ``quality_factor``, and under xyz ``seed`` and ``device_spread``) are compared with the
simulator's at the start-up query; a difference is logged as an error with the arguments
that fix it and reported in diagnostics (``simulator_mismatch``). See docs/nodes.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterEvent, ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.client import Client
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events
from rclpy.task import Future
from sensor_msgs.msg import Imu, Temperature

from ..interfaces import (
    AXES,
    ESTIMATOR_STATUS_SUFFIX,
    UNMEASURED_VARIANCE,
    celsius_to_kelvin,
    status_name,
)
from ..model.reduced import OperatingPoint
from ..sensor.diagnostics import diagnose, diagnose_axes
from ..sensor.estimation import RateEstimator, VarianceCache
from ..sensor.settings import CHECKED_NAMES, ESTIMATOR, UNIT_DRAW_NAMES
from ._common import (
    INPUT_QOS,
    SENSOR_QOS,
    ConfiguredNode,
    ImuTemplate,
    to_status,
    until_shutdown,
)
from ._parameters import FOLLOWED_NAMES, argument_text, resolve_node_name, specs

__all__ = ["RateEstimatorNode"]

_THROTTLE_S = 5.0
_SYNC_PERIOD_S = 0.5
_SENSED_KEEP = 256  # sensed temperatures kept, by stamp, to pair with their frequencies
_JOIN_KEEP = 64  # stamps of the three-axis unit waiting for the rest of their axes


class RateEstimatorNode(ConfiguredNode):
    """Closed-form FM rate estimator. Keyword arguments go to rclpy.node.Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(ESTIMATOR, specs(ESTIMATOR), **kwargs)
        cfg = self.config
        self._estimator = self._make_estimator()
        self._variance = VarianceCache(self._estimator, measured_rate=True)
        self._imu = ImuTemplate(str(cfg["frame_id"]), str(cfg["sensitive_axis"]))
        self._last_rate = 0.0
        self._dropped = 0
        self._dropped_total = 0
        self._published = 0

        self._pub = self.create_publisher(Imu, "rate_estimate", SENSOR_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._sub = self.create_subscription(
            Vector3Stamped,
            "modal_frequencies",
            until_shutdown(self, self._on_frequencies),
            INPUT_QOS,
        )
        self._diag_timer = self.create_timer(1.0, until_shutdown(self, self._publish_diagnostics))
        self._diag_name = status_name(self.get_fully_qualified_name(), ESTIMATOR_STATUS_SUFFIX)

        self._sim_name = resolve_node_name(
            "simulator_node", str(cfg["simulator_node"]), self.get_namespace()
        )
        self._synced = False
        self._event_seq = 0
        self._sync_future: Future | None = None
        self._mismatch: list[str] = []
        if cfg["follow_simulator"]:
            self._events = self.create_subscription(
                ParameterEvent,
                "/parameter_events",
                self._on_parameter_event,
                qos_profile_parameter_events,
            )
            service = f"{self._sim_name}/get_parameters"
            self._client: Client = self.create_client(GetParameters, service)
            # Steady clock: the query must run even while a simulated clock is paused.
            self._sync_timer = self.create_timer(
                _SYNC_PERIOD_S, self._sync, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
        self._sensed: dict[tuple[int, int], float] = {}
        self._sensed_last = self.temperature.temperature_k
        self._temp_sub: Any = None
        self._waiting: tuple[tuple[int, int], Vector3Stamped] | None = None
        if self.axes is not None:
            self._init_axes()
        self._watch_temperature()
        self._live = True

    def _make_estimator(self, op: OperatingPoint | None = None) -> RateEstimator:
        t = self.temperature
        return RateEstimator(
            self.op if op is None else op,
            self.noise,
            temperature_k=t.temperature_k,
            thermal=self.thermal,
            compensation=t.temperature_compensation,
        )

    # Parameters ----------------------------------------------------------------------------
    def _validate_extra(self, candidate: Mapping[str, Any], changed: set[str]) -> dict[str, Any]:
        if "simulator_node" in changed:  # read-only: judged at start-up, before any client
            resolve_node_name(
                "simulator_node", str(candidate["simulator_node"]), self.get_namespace()
            )
        return {}

    def _apply(self, changed: set[str], derived: Mapping[str, Any]) -> None:
        cfg = self.config
        if "op" in derived or "noise" in derived or "temperature" in derived:
            self._estimator = self._make_estimator()
            self._watch_temperature()
            self._variance = VarianceCache(self._estimator, measured_rate=True)
            if self.axes is not None:
                self._axis_estimators()
        if changed & {"frame_id", "sensitive_axis"}:
            self._imu = ImuTemplate(str(cfg["frame_id"]), str(cfg["sensitive_axis"]))
        summary = ", ".join(f"{n}={cfg[n]}" for n in sorted(changed))
        self.get_logger().info(f"applied {summary}")

    def _follow(self, params: list[Parameter[Any]], source: str) -> None:
        todo = [p for p in params if p.value != self.config.get(p.name)]
        if not todo:
            return
        result = self.set_parameters_atomically(todo)
        if not result.successful:
            self.get_logger().error(
                f"cannot follow {self._sim_name} ({source}): {result.reason}; keeping the "
                "current operating point"
            )

    def _on_parameter_event(self, msg: ParameterEvent) -> None:
        if msg.node != self._sim_name:
            return
        self._event_seq += 1
        params = [
            Parameter.from_parameter_msg(p)
            for p in (*msg.new_parameters, *msg.changed_parameters)
            if p.name in FOLLOWED_NAMES
        ]
        if params:
            self._follow(params, "parameter event")

    def _sync(self) -> None:
        """Query the simulator's current values whenever it (re)appears."""
        if not self._client.service_is_ready():
            self._synced = False
            return
        if self._synced or self._sync_future is not None:
            return
        names = (*FOLLOWED_NAMES, *CHECKED_NAMES)
        request = GetParameters.Request(names=list(names))
        seq = self._event_seq
        future = self._client.call_async(request)
        self._sync_future = future

        def done(f: Future) -> None:
            self._sync_future = None
            if seq != self._event_seq:
                return  # a newer event arrived meanwhile; ask again on the next tick
            response = f.result()
            if response is None:
                return
            got = {
                n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v))
                for n, v in zip(names, response.values, strict=False)
                if v.type != ParameterType.PARAMETER_NOT_SET
            }
            self._follow([got[n] for n in FOLLOWED_NAMES if n in got], "start-up query")
            self._check_shared({n: got[n].value for n in CHECKED_NAMES if n in got})
            self._synced = True

        future.add_done_callback(done)

    def _check_shared(self, theirs: Mapping[str, Any]) -> None:
        """Report the read-only settings in which this node differs from the simulator."""
        three = self.axes is not None
        differ = [
            n
            for n, v in theirs.items()
            if (three or n not in UNIT_DRAW_NAMES) and v != self.config[n]
        ]
        self._mismatch = differ
        if differ:
            sim = ", ".join(f"{n}={theirs[n]!r}" for n in differ)
            own = ", ".join(f"{n}={self.config[n]!r}" for n in differ)
            fix = " ".join(f"-p {n}:={argument_text(theirs[n])}" for n in differ)
            self.get_logger().error(
                f"{self._sim_name} runs with {sim}; this node has {own} (read-only, not "
                f"followed), so it inverts another device; start it with --ros-args {fix}"
            )

    # Temperature -------------------------------------------------------------------------
    def _watch_temperature(self) -> None:
        """With compensation on, follow gyro_sim's on-chip sensor (``imu/temperature``)."""
        if self._temp_sub is None and self.temperature.temperature_compensation:
            self._temp_sub = self.create_subscription(
                Temperature,
                "imu/temperature",
                until_shutdown(self, self._on_temperature),
                INPUT_QOS,
            )

    def _on_temperature(self, msg: Temperature) -> None:
        kelvin = celsius_to_kelvin(float(msg.temperature))
        if not (math.isfinite(kelvin) and kelvin > 0):
            return
        # By stamp: the frequencies of the same sample may arrive before or after it.
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._sensed[key] = kelvin
        self._sensed_last = kelvin
        if len(self._sensed) > _SENSED_KEEP:
            self._sensed.pop(next(iter(self._sensed)))
        if self.axes is not None:
            for i, m in self._axis_waiting.pop(key, ()):
                self._estimate_axis(i, m, kelvin)
        if self._waiting is not None and self._waiting[0] == key:
            _, waiting = self._waiting
            self._waiting = None
            self._estimate(waiting, kelvin)

    # Estimation ----------------------------------------------------------------------------
    def _drop(self, text: str) -> None:
        self._dropped += 1
        self._dropped_total += 1
        self.get_logger().warning(text, throttle_duration_sec=_THROTTLE_S)

    def _on_frequencies(self, msg: Vector3Stamped) -> None:
        lo, hi, z = msg.vector.x, msg.vector.y, msg.vector.z
        if not (math.isfinite(lo) and math.isfinite(hi) and z in (-1.0, 0.0, 1.0)):
            self._drop(
                f"dropped modal_frequencies ({lo!r}, {hi!r}, whirl {z!r}): not a measurement"
            )
            return
        if self._estimator.compensation:
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            sensed = self._sensed.get(key)
            if sensed is None:
                # Its temperature is still on its way: wait for it, at most one sample.
                self._flush_waiting()
                self._waiting = (key, msg)
                return
            self._estimate(msg, sensed)
        else:
            self._estimate(msg, None)

    def _flush_waiting(self) -> None:
        if self._waiting is not None:
            _, old = self._waiting
            self._waiting = None
            self._estimate(old, self._sensed_last)

    def _estimate(self, msg: Vector3Stamped, sensed: float | None) -> None:
        lo, hi, z = msg.vector.x, msg.vector.y, msg.vector.z
        if sensed is None:
            rate, ok = self._estimator.estimate_scalar(lo, hi, int(z))
        else:
            rate, ok = self._estimator.estimate_scalar_at(lo, hi, int(z), sensed)
        if not ok:
            self._drop(
                f"dropped modal_frequencies lower={lo:.9g} Hz, upper={hi:.9g} Hz: no rate "
                f"produces this pair at vdc_drive={self.op.vdc_drive:.6g} V, "
                f"vdc_sense={self.op.vdc_sense:.6g} V"
            )
            return
        var = self._variance.variance(rate, lo, hi)
        self._last_rate = rate
        frame = msg.header.frame_id or str(self.config["frame_id"])
        self._pub.publish(self._imu.fill(msg.header.stamp, self._last_rate, var, frame))
        self._published += 1

    def _publish_diagnostics(self) -> None:
        if self.axes is not None:
            self._publish_diagnostics_axes()
            return
        following = self._sim_name if self.config["follow_simulator"] else "off"
        d = diagnose(
            self.op,
            self._last_rate,
            noise=self.noise,
            mode_match=bool(self.config["mode_match"]),
            invalid_estimates=self._dropped,
            extra=[
                ("following", following),
                ("synced_with_simulator", str(self._synced).lower()),
                ("simulator_mismatch", ",".join(self._mismatch) or "none"),
                ("estimates_published", str(self._published)),
                ("dropped_total", str(self._dropped_total)),
                ("sensitive_axis", str(self.config["sensitive_axis"])),
            ],
        )
        self._dropped = 0
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [to_status(d, self._diag_name)]
        self._pub_diag.publish(msg)

    # The three-axis unit (sensitive_axis xyz) ------------------------------------------------
    def _init_axes(self) -> None:
        self._axis_estimators()
        self._joins: dict[tuple[int, int], list[tuple[float, float, bool] | None]] = {}
        self._axis_waiting: dict[tuple[int, int], list[tuple[int, Vector3Stamped]]] = {}
        self._axis_last = [0.0, 0.0, 0.0]
        self._axis_dropped = [0, 0, 0]
        self._incomplete = 0
        self._axis_subs = [
            self.create_subscription(
                Vector3Stamped,
                f"modal_frequencies/{a}",
                until_shutdown(self, lambda msg, i=i: self._on_axis_frequencies(i, msg)),
                INPUT_QOS,
            )
            for i, a in enumerate(AXES)
        ]

    def _axis_estimators(self) -> None:
        assert self.axes is not None
        self._axis_est = [self._make_estimator(op) for op in self.axes.ops]
        self._axis_var = [VarianceCache(e, measured_rate=True) for e in self._axis_est]

    def _on_axis_frequencies(self, i: int, msg: Vector3Stamped) -> None:
        lo, hi, z = msg.vector.x, msg.vector.y, msg.vector.z
        if not (math.isfinite(lo) and math.isfinite(hi) and z in (-1.0, 0.0, 1.0)):
            self._axis_dropped[i] += 1
            self._drop(
                f"dropped modal_frequencies/{AXES[i]} ({lo!r}, {hi!r}, whirl {z!r}): "
                "not a measurement"
            )
            return
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if not self._axis_est[i].compensation:
            self._estimate_axis(i, msg, None)
            return
        sensed = self._sensed.get(key)
        if sensed is not None:
            self._estimate_axis(i, msg, sensed)
            return
        # Its temperature is still on its way: wait for it, at most one other stamp.
        self._axis_waiting.setdefault(key, []).append((i, msg))
        while len(self._axis_waiting) > 2:
            for j, old in self._axis_waiting.pop(next(iter(self._axis_waiting))):
                self._estimate_axis(j, old, self._sensed_last)

    def _estimate_axis(self, i: int, msg: Vector3Stamped, sensed: float | None) -> None:
        lo, hi, z = msg.vector.x, msg.vector.y, msg.vector.z
        est = self._axis_est[i]
        if sensed is None:
            rate, ok = est.estimate_scalar(lo, hi, int(z))
        else:
            rate, ok = est.estimate_scalar_at(lo, hi, int(z), sensed)
        if ok:
            var = self._axis_var[i].variance(rate, lo, hi)
            self._axis_last[i] = rate
        else:
            rate, var = 0.0, UNMEASURED_VARIANCE
            self._axis_dropped[i] += 1
            self._drop(
                f"modal_frequencies/{AXES[i]} lower={lo:.9g} Hz, upper={hi:.9g} Hz: no rate "
                f"produces this pair; axis {AXES[i]} sent as unmeasured"
            )
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        entry = self._joins.setdefault(key, [None, None, None])
        entry[i] = (rate, var, ok)
        if any(e is None for e in entry):
            while len(self._joins) > _JOIN_KEEP:
                self._joins.pop(next(iter(self._joins)))
                self._incomplete += 1
            return
        del self._joins[key]
        done = [e for e in entry if e is not None]
        if not any(e[2] for e in done):
            return
        frame = msg.header.frame_id or str(self.config["frame_id"])
        imu = self._imu.fill_axes(
            msg.header.stamp,
            (done[0][0], done[1][0], done[2][0]),
            (done[0][1], done[1][1], done[2][1]),
            frame,
        )
        self._pub.publish(imu)
        self._published += 1

    def _publish_diagnostics_axes(self) -> None:
        assert self.axes is not None
        following = self._sim_name if self.config["follow_simulator"] else "off"
        per_axis = [
            diagnose(
                op,
                self._axis_last[i],
                noise=self.noise,
                mode_match=bool(self.config["mode_match"]),
                invalid_estimates=self._axis_dropped[i],
            )
            for i, op in enumerate(self.axes.ops)
        ]
        d = diagnose_axes(
            per_axis,
            self.axes,
            estimates_rad_s=tuple(self._axis_last),
            misalignment=False,
            extra=[
                ("following", following),
                ("synced_with_simulator", str(self._synced).lower()),
                ("simulator_mismatch", ",".join(self._mismatch) or "none"),
                ("estimates_published", str(self._published)),
                ("dropped_total", str(self._dropped_total)),
                ("incomplete_stamps_total", str(self._incomplete)),
                ("sensitive_axis", str(self.config["sensitive_axis"])),
            ],
        )
        self._dropped = 0
        self._axis_dropped = [0, 0, 0]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [to_status(d, self._diag_name)]
        self._pub_diag.publish(msg)
