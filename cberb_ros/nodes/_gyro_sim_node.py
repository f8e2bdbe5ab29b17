"""The gyro_sim node: the CBERB FM gyroscope as a ROS 2 IMU (REP 145, REP 103).

The rate comes from the ``input`` parameter's topic: ``spin_rate_cmd``
(geometry_msgs/Vector3Stamped, rad/s in the sensor frame), ``truth/imu`` (sensor_msgs/Imu,
an ideal IMU's angular velocity) or ``truth/odom`` (nav_msgs/Odometry, twist.twist.angular in
the child frame), or from a built-in profile until the first message. Publishes
``modal_frequencies`` (x lower Hz, y upper Hz, z whirl sign of the lower mode),
``imu/data_raw`` (sensor_msgs/Imu, the simulator's own FM rate estimate on the sensitive
axis), ``spin_rate_applied`` (the rate the model applied, same stamp), ``imu/temperature``
and ``/diagnostics``. With ``sensitive_axis`` xyz it runs three gyros
(``sensor.three_axis``) on the whole rate vector and publishes ``modal_frequencies/x``,
``/y``, ``/z`` and all three rates in one Imu. See docs/nodes.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import ROSClock
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from sensor_msgs.msg import Imu, Temperature

from ..bags.cdr import imu_motion, odometry_twist_angular, vector3_stamped_vector
from ..bags.errors import BagError
from ..interfaces import (
    AXES,
    GYRO_STATUS_SUFFIX,
    NS_PER_S,
    RATE_INPUTS,
    THREE_AXES,
    UNMEASURED_VARIANCE,
    celsius_to_kelvin,
    kelvin_to_celsius,
    period_ns,
    status_name,
)
from ..sensor.diagnostics import diagnose, diagnose_axes, error_budget_values, gyro_sim_values
from ..sensor.measurement import FmGyroSimulator, Sample
from ..sensor.profiles import RateProfile
from ..sensor.settings import GYRO_SIM, PROFILE_NAMES
from ..sensor.three_axis import ThreeAxisGyro, ThreeAxisSample
from ..sensor.truth import Vector3, applied_vector, finite, rates_on_axes
from ._common import (
    COMMAND_QOS,
    INPUT_QOS,
    SENSOR_QOS,
    TRUTH_QOS,
    ConfiguredNode,
    SideTopic,
    imu_record,
    temperature_record,
    to_status,
    until_shutdown,
    vector3_record,
)
from ._parameters import profile_from, specs

__all__ = ["GyroSimNode"]

# A timer this late (or a clock jump this large) restarts the sample clock instead of
# back-filling every missed sample.
_MAX_CATCH_UP_NS = NS_PER_S // 2
_THROTTLE_S = 5.0


def _component(axis: str) -> int:
    """Index of the rate component that drives the one-axis model (x's for the unit)."""
    return AXES.index(axis) if axis in AXES else 0


class GyroSimNode(ConfiguredNode):
    """Simulated CBERB gyroscope. Keyword arguments go to rclpy.node.Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(GYRO_SIM, specs(GYRO_SIM), **kwargs)
        cfg = self.config
        self._profile: RateProfile = profile_from(cfg)
        self._period = period_ns(float(cfg["publish_rate"]))
        # One gyro (the sensitive axis) or the three-axis unit, never both.
        self._sim: FmGyroSimulator | None = None
        self._unit: ThreeAxisGyro | None = None
        if self.axes is None:
            self._sim = FmGyroSimulator(
                self.op,
                self.noise,
                sample_rate_hz=NS_PER_S / self._period,
                seed=int(cfg["seed"]),
                thermal=self.thermal,
                temperature=self.temperature,
                sensitive_axis=str(cfg["sensitive_axis"]),
            )
        else:
            self._unit = ThreeAxisGyro(
                self.axes,
                self.noise,
                sample_rate_hz=NS_PER_S / self._period,
                seed=int(cfg["seed"]),
                thermal=self.thermal,
                temperature=self.temperature,
            )
        self._axis = str(cfg["sensitive_axis"])
        self._axis_index = _component(self._axis)
        self._records(str(cfg["frame_id"]))
        self._input = str(cfg["input"])
        self._input_topic = RATE_INPUTS[self._input]

        # The rate the input asks for on the sensitive axis (command, or truth component).
        self._command = 0.0
        self._command_xyz = (0.0, 0.0, 0.0)  # the whole command (the three-axis unit's)
        self._have_command = False
        # Truth inputs: the latest valid message, held until the next (zero-order hold).
        self._truth_xyz: Vector3 | None = None
        # The latest truth linear acceleration (m/s^2, sensor frame; specific force as an IMU
        # reports it, gravity included), each sample's acceleration input of the sensor
        # model. Only input=imu carries one (unless its covariance says "not provided"); with
        # command or odometry it stays None, and the model then sees no acceleration.
        self.truth_acceleration_m_s2: Vector3 | None = None
        self._truth_ns: int | None = None  # node clock at the last truth (or first sample)
        self._truth_received = 0
        self._truth_dropped = 0
        self._truth_stale = False
        self._frame_noted = False
        self._profile_t0: int | None = None
        self._next_ns: int | None = None
        self._last: Sample | None = None
        self._counts = {"dropped": 0, "invalid": 0, "clamped": 0}
        self._totals = {"dropped": 0, "invalid": 0, "clamped": 0, "published": 0, "resyncs": 0}

        # Side topics go out only while subscribed (SideTopic); imu/data_raw always does.
        self._pub_freq = SideTopic(self, Vector3Stamped, "modal_frequencies", SENSOR_QOS)
        if self._unit is not None:
            self._init_axes(str(cfg["frame_id"]))
        self._pub_imu = self.create_publisher(Imu, "imu/data_raw", SENSOR_QOS)
        self._pub_temp = SideTopic(self, Temperature, "imu/temperature", SENSOR_QOS)
        self._pub_applied = SideTopic(self, Vector3Stamped, "spin_rate_applied", SENSOR_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # The rate input is taken at each sample tick (``_take_input``), not by the
        # executor: a sample holds the latest message anyway (keep-last 1), and a callback
        # per message would wake the executor a second time per period, which at a
        # simulator's 1 kHz costs about as much as the sample itself. Raw: the few fields
        # used are read straight from the CDR bytes (a full deserialisation costs tens of
        # microseconds). The callback stays the handler should an executor service it.
        handlers: dict[str, tuple[type, Callable[[bytes], None]]] = {
            "imu": (Imu, self._on_truth_imu),
            "odometry": (Odometry, self._on_truth_odometry),
            "command": (Vector3Stamped, self._on_command),
        }
        msg_type, handler = handlers[self._input]
        qos = COMMAND_QOS if self._input == "command" else TRUTH_QOS
        # Every tick takes, publisher or not: gating the take on the subscription's matched
        # event would leave the input unread until the executor gets to that event, and a
        # truth that starts moving at the match (truth_imu's start_subscribers) was missed.
        self._sub = self.create_subscription(msg_type, self._input_topic, handler, qos, raw=True)
        self._input_handler = handler
        self._now_ns = 0  # the node clock at the tick taking the input
        self._system_time = True
        self._on_clock_source([])
        self.add_post_set_parameters_callback(self._on_clock_source)
        if self.temperature.temperature_input:
            self._temp_sub = self.create_subscription(
                Temperature, "temperature", self._on_temperature, INPUT_QOS
            )
        self._temperature_msgs = 0
        self._timer = self.create_timer(self._period / NS_PER_S, until_shutdown(self, self._tick))
        self._diag_timer = self.create_timer(1.0, until_shutdown(self, self._publish_diagnostics))
        self._diag_name = status_name(self.get_fully_qualified_name(), GYRO_STATUS_SUFFIX)
        self._live = True

    @property
    def subscriptions(self) -> Iterator[Subscription]:
        """The subscriptions an executor services: all but the rate input, polled per tick."""
        polled = getattr(self, "_sub", None)  # (not yet set while Node.__init__ runs)
        return (s for s in super().subscriptions if s is not polled)

    def _records(self, frame_id: str) -> None:
        """The outgoing messages, kept serialised (``StampedRecord``): built once per frame."""
        self._imu = imu_record(frame_id, self._axis)
        self._freq = vector3_record(frame_id)
        self._applied = vector3_record(frame_id)
        self._temp = temperature_record(frame_id, self.temperature.temperature_sensor_noise_k**2)

    # Parameters ----------------------------------------------------------------------------
    def _validate_extra(self, candidate: Mapping[str, Any], changed: set[str]) -> dict[str, Any]:
        if changed & set(PROFILE_NAMES):
            return {"profile": profile_from(candidate)}
        return {}

    def _apply(self, changed: set[str], derived: Mapping[str, Any]) -> None:
        cfg = self.config
        if self._sim is not None:
            self._sim.retune(
                op=derived.get("op"),
                noise=derived.get("noise"),
                temperature=derived.get("temperature"),
            )
        if self._unit is not None:
            self._unit.retune(
                setup=derived.get("axes"),
                noise=derived.get("noise"),
                temperature=derived.get("temperature"),
            )
        if "temperature" in derived:
            self._temp = temperature_record(
                str(cfg["frame_id"]), self.temperature.temperature_sensor_noise_k**2
            )
        if "publish_rate" in changed:
            self._period = period_ns(float(cfg["publish_rate"]))
            if self._sim is not None:
                self._sim.retune(sample_rate_hz=NS_PER_S / self._period)
            if self._unit is not None:
                self._unit.retune(sample_rate_hz=NS_PER_S / self._period)
            self.destroy_timer(self._timer)
            # The next sample keeps its time; only the spacing after it changes.
            self._timer = self.create_timer(
                self._period / NS_PER_S, until_shutdown(self, self._tick)
            )
        if "profile" in derived:
            self._profile = derived["profile"]
            if "profile" in changed:
                self._have_command = False  # a new profile drives until the next command
                self._profile_t0 = None
        if changed & {"frame_id", "sensitive_axis"}:
            self._axis = str(cfg["sensitive_axis"])
            self._axis_index = _component(self._axis)
            if self._sim is not None:  # (a change to or from xyz is refused)
                self._sim.retune(sensitive_axis=self._axis)
            self._records(str(cfg["frame_id"]))
            if self._truth_xyz is not None:
                self._command = rates_on_axes(self._truth_xyz, self._axis)[0]
        summary = ", ".join(f"{n}={cfg[n]}" for n in sorted(changed))
        self.get_logger().info(f"applied {summary}")

    def _on_clock_source(self, _params: list[Parameter]) -> None:
        """Whether the node clock reads the system clock (``use_sim_time`` off).

        Then the tick reads it with ``time.time_ns()``, the same CLOCK_REALTIME rcl reads for
        ROS time without an override, at a tenth of the cost of ``Clock.now()`` after the
        timer's sleep. rclpy's TimeSource switches the override in its on-set callback, so
        this post-set callback sees the outcome.
        """
        clock = self.get_clock()
        self._system_time = isinstance(clock, ROSClock) and not clock.ros_time_is_active

    def _clock_ns(self) -> int:
        """The node clock, integer ns."""
        if self._system_time:
            return time.time_ns()
        return self.get_clock().now().nanoseconds

    # Input ---------------------------------------------------------------------------------
    def _take_input(self) -> None:
        """Take the rate input's latest message, if one came since the last tick."""
        sub = self._sub
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, True)
        if taken is not None:
            self._input_handler(taken[0])

    def _dropped_unreadable(self, exc: BagError) -> None:
        if self._input == "command":
            self._counts["dropped"] += 1
            self._totals["dropped"] += 1
        else:
            self._count_dropped()
        self.get_logger().warning(
            f"dropped {self._input_topic}: {exc}", throttle_duration_sec=_THROTTLE_S
        )

    def _on_command(self, raw: bytes) -> None:
        try:
            _, vector = vector3_stamped_vector(raw)
        except BagError as exc:
            self._dropped_unreadable(exc)
            return
        if self._unit is not None:
            self._on_command_xyz(vector)
            return
        value = vector[self._axis_index]
        if not math.isfinite(value):
            self._counts["dropped"] += 1
            self._totals["dropped"] += 1
            self.get_logger().warning(
                f"dropped spin_rate_cmd with {self._axis}={value!r}; "
                f"holding {self._command:g} rad/s",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        self._command = float(value)
        self._have_command = True

    def _on_truth_imu(self, raw: bytes) -> None:
        try:
            m = imu_motion(raw)
        except BagError as exc:
            self._dropped_unreadable(exc)
            return
        # REP 145: covariance[0] = -1 marks the acceleration as not provided.
        given = m.linear_acceleration_cov0 != -1.0
        accel = m.linear_acceleration_m_s2 if given else None
        self._take_truth(m.angular_velocity_rad_s, accel, m.frame_id)

    def _on_truth_odometry(self, raw: bytes) -> None:
        # nav_msgs/Odometry: the twist is in child_frame_id, the body (sensor) frame.
        try:
            child, angular = odometry_twist_angular(raw)
        except BagError as exc:
            self._dropped_unreadable(exc)
            return
        self._take_truth(angular, None, child)

    def _count_dropped(self) -> None:
        self._counts["dropped"] += 1
        self._totals["dropped"] += 1
        self._truth_dropped += 1

    def _take_truth(self, rate_xyz: Vector3, accel: Vector3 | None, frame: str) -> None:
        """Hold a truth message's rate (and acceleration) until the next; drop a non-finite one."""
        if not finite(rate_xyz, accel):
            self._count_dropped()
            self.get_logger().warning(
                f"dropped {self._input_topic} with angular velocity {rate_xyz!r}"
                + (f", linear acceleration {accel!r}" if accel is not None else "")
                + f": not finite; holding {self._command:g} rad/s",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        self._truth_xyz = rate_xyz
        self.truth_acceleration_m_s2 = accel
        # The component on the sensitive axis drives the one-axis model.
        self._command = float(rate_xyz[self._axis_index])
        self._command_xyz = (float(rate_xyz[0]), float(rate_xyz[1]), float(rate_xyz[2]))
        self._have_command = True
        # Taken at a tick: that tick's clock (an executor's callback reads the clock).
        self._truth_ns = self._now_ns if self._now_ns else self._clock_ns()
        self._truth_received += 1
        if not self._frame_noted:
            self._frame_noted = True
            self.get_logger().info(
                f"{self._input_topic} in frame {frame!r} taken as the sensor frame "
                f"{self.config['frame_id']!r} (no transform)"
            )

    @property
    def truth_messages(self) -> int:
        """Valid truth messages taken so far."""
        return self._truth_received

    def _on_temperature(self, msg: Temperature) -> None:
        value = float(msg.temperature)
        kelvin = celsius_to_kelvin(value)
        if not (math.isfinite(value) and kelvin > 0):
            self._counts["dropped"] += 1
            self._totals["dropped"] += 1
            self.get_logger().warning(
                f"dropped temperature {value!r} degC: not a temperature",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        if self._sim is not None:
            self._sim.set_temperature(kelvin)
        if self._unit is not None:
            self._unit.set_temperature(kelvin)
        self._temperature_msgs += 1

    def _rate_at(self, stamp_ns: int) -> float:
        if self._have_command or self._profile.kind == "none":
            return self._command
        if self._profile_t0 is None or stamp_ns < self._profile_t0:
            self._profile_t0 = stamp_ns
        return self._profile.at((stamp_ns - self._profile_t0) / NS_PER_S)

    # Output --------------------------------------------------------------------------------
    def _tick(self) -> None:
        now = self._clock_ns()
        self._now_ns = now
        self._take_input()
        self._now_ns = 0
        nxt = self._next_ns
        if nxt is None or now < nxt - self._period or now - nxt > _MAX_CATCH_UP_NS:
            if nxt is not None:
                self._totals["resyncs"] += 1
            nxt = self._scheduled_ns(now)
        # Samples sit on a regular grid of the node clock; a late tick publishes the ones it
        # owes (like an IMU driver draining its FIFO), so the record has no gaps.
        while nxt <= now:
            self._publish_sample(nxt)
            nxt += self._period
        self._next_ns = nxt

    def _scheduled_ns(self, now_ns: int) -> int:
        """When the timer was due for the call running now (at most ``now_ns``).

        The grid starts on the timer's own schedule rather than at the callback's ``now``:
        a grid a callback latency after the schedule leaves a sample to the next tick, a
        whole period late, whenever a tick runs with less latency than the first one did.
        ``now_ns`` is read before the timer, so the estimate errs early, never late.
        """
        until = self._timer.time_until_next_call()
        if until is None:
            return now_ns
        return min(now_ns, now_ns + int(until) - self._period)

    def _publish_sample(self, stamp_ns: int) -> None:
        if self._unit is not None:
            self._publish_axes(stamp_ns, self._unit)
            return
        assert self._sim is not None
        s = self._sim.step(self._rate_at(stamp_ns), self.truth_acceleration_m_s2)
        # The temperature first: a compensating rate_estimator pairs it with the frequencies.
        if self._pub_temp.heard:
            self._pub_temp.pub.publish(
                self._temp.fill(stamp_ns, kelvin_to_celsius(s.temperature_k))
            )
        if self._pub_freq.heard:
            self._pub_freq.pub.publish(
                self._freq.fill(stamp_ns, s.lower_hz, s.upper_hz, float(s.whirl))
            )
        if self._pub_applied.heard:
            self._pub_applied.pub.publish(
                self._applied.fill(stamp_ns, *applied_vector((s.rate_rad_s,), self._axis))
            )
        if s.valid:
            self._pub_imu.publish(self._imu.fill(stamp_ns, s.rate_estimate_rad_s, s.rate_variance))
            self._totals["published"] += 1
        else:
            self._counts["invalid"] += 1
            self._totals["invalid"] += 1
            self.get_logger().warning(
                f"no rate produces lower={s.lower_hz:.9g} Hz, upper={s.upper_hz:.9g} Hz; "
                "imu/data_raw sample skipped",
                throttle_duration_sec=_THROTTLE_S,
            )
        if s.clamped:
            self._counts["clamped"] += 1
            self._totals["clamped"] += 1
            self.get_logger().warning(
                f"{self._input_topic} beyond the stable range clamped to {s.rate_rad_s:.6g} rad/s",
                throttle_duration_sec=_THROTTLE_S,
            )
        if self._truth_ns is None:
            self._truth_ns = stamp_ns  # a truth input's silence counts from the first sample
        self._last = s

    def _sim_values(
        self,
        source: str,
        estimate_rad_s: float | None,
        axis: str,
        temperature_k: float | None,
        age_s: float | None,
    ) -> list[tuple[str, str]]:
        """The diagnostics' gyro_sim keys (one axis or the unit's x gyro)."""
        return gyro_sim_values(
            rate_source=source,
            command_rad_s=self._command,
            estimate_rad_s=estimate_rad_s,
            sensitive_axis=axis,
            frame_id=str(self.config["frame_id"]),
            publish_rate_hz=NS_PER_S / self._period,
            published=self._totals["published"],
            dropped_total=self._totals["dropped"],
            invalid_total=self._totals["invalid"],
            clamped_total=self._totals["clamped"],
            resyncs=self._totals["resyncs"],
            temperature_k=temperature_k,
            rate_input=self._input,
            truth_timeout_s=float(self.config["truth_timeout_s"]),
            truth_received=self._truth_received,
            truth_age_s=age_s,
            dropped_truth_total=self._truth_dropped,
        )

    def _truth_watch(self) -> tuple[list[str], float | None]:
        """A silent truth input's warning (logged once per silence), and the truth's age."""
        warnings: list[str] = []
        age_s: float | None = None
        if self._input != "command" and self._truth_ns is not None:
            age_s = max(0, self.get_clock().now().nanoseconds - self._truth_ns) / NS_PER_S
            timeout_s = float(self.config["truth_timeout_s"])
            stale = age_s > timeout_s
            if stale:
                if self._have_command:
                    held = f"holding {self._command:g} rad/s"
                elif self._profile.kind != "none":
                    held = f"profile {self._profile.kind} drives"
                else:
                    held = "rate 0"
                if not self._truth_received:
                    held = "none received yet; " + held
                note = f"no {self._input_topic} for {age_s:.3g} s (timeout {timeout_s:g} s); {held}"
                warnings.append(note)
                if not self._truth_stale:
                    self.get_logger().warning(note)
            self._truth_stale = stale
            if not self._truth_received:
                age_s = None
        return warnings, age_s

    def _publish_diagnostics(self) -> None:
        if self._unit is not None:
            self._publish_diagnostics_axes(self._unit)
            return
        s = self._last
        rate = s.rate_rad_s if s is not None else self._command
        if self._have_command or self._profile.kind == "none":
            source = self._input_topic
        else:
            source = f"profile {self._profile.kind}"
        warnings, age_s = self._truth_watch()
        d = diagnose(
            self.op,
            rate,
            noise=self.noise,
            mode_match=bool(self.config["mode_match"]),
            clamped=self._counts["clamped"] > 0,
            dropped_commands=self._counts["dropped"],
            invalid_estimates=self._counts["invalid"],
            warnings=warnings,
            extra=self._sim_values(
                source,
                s.rate_estimate_rad_s if s else None,
                self._axis,
                s.temperature_k if s else None,
                age_s,
            )
            + list(error_budget_values(self.op, self.noise, self.thermal, self.temperature)),
        )
        for k in self._counts:
            self._counts[k] = 0
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [to_status(d, self._diag_name)]
        self._pub_diag.publish(msg)

    # The three-axis unit (sensitive_axis xyz) ------------------------------------------------
    def _init_axes(self, frame_id: str) -> None:
        self._pub_freq_axes = tuple(
            SideTopic(self, Vector3Stamped, f"modal_frequencies/{a}", SENSOR_QOS) for a in AXES
        )
        self._last_axes: ThreeAxisSample | None = None
        self._invalid_axes = [0, 0, 0]

    def _on_command_xyz(self, value: Vector3) -> None:
        if not all(math.isfinite(c) for c in value):
            self._counts["dropped"] += 1
            self._totals["dropped"] += 1
            self.get_logger().warning(
                f"dropped spin_rate_cmd {value!r}: not finite; holding {self._command_xyz!r} rad/s",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        self._command_xyz = value
        self._command = value[0]
        self._have_command = True

    def _body_rate_at(self, stamp_ns: int) -> tuple[float, float, float]:
        """The body rate vector: the command, or the profile about every axis."""
        if self._have_command or self._profile.kind == "none":
            return self._command_xyz
        r = self._rate_at(stamp_ns)
        return (r, r, r)

    def _publish_axes(self, stamp_ns: int, unit: ThreeAxisGyro) -> None:
        s = unit.step(*self._body_rate_at(stamp_ns), self.truth_acceleration_m_s2)
        if self._pub_temp.heard:
            self._pub_temp.pub.publish(
                self._temp.fill(stamp_ns, kelvin_to_celsius(s.temperature_k))
            )
        rates = [0.0, 0.0, 0.0]
        variances = [UNMEASURED_VARIANCE] * 3
        freq = self._freq
        for i, (g, pub) in enumerate(zip(s, self._pub_freq_axes, strict=True)):
            if pub.heard:
                pub.pub.publish(freq.fill(stamp_ns, g.lower_hz, g.upper_hz, float(g.whirl)))
            if g.valid:
                rates[i] = g.rate_estimate_rad_s
                variances[i] = g.rate_variance
            else:
                self._invalid_axes[i] += 1
        valid = [g.valid for g in s]
        if any(valid):
            imu = self._imu.fill(stamp_ns, *rates, *variances)
            self._pub_imu.publish(imu)
            self._totals["published"] += 1
        if self._pub_applied.heard:
            self._pub_applied.pub.publish(
                self._applied.fill(stamp_ns, s.x.rate_rad_s, s.y.rate_rad_s, s.z.rate_rad_s)
            )
        if not all(valid):
            self._counts["invalid"] += 1
            self._totals["invalid"] += 1
            bad = ", ".join(a for a, ok in zip(AXES, valid, strict=True) if not ok)
            self.get_logger().warning(
                f"no rate produces the frequencies of axis {bad}; its rate is sent as "
                f"unmeasured (variance {UNMEASURED_VARIANCE:g})",
                throttle_duration_sec=_THROTTLE_S,
            )
        if any(g.clamped for g in s):
            self._counts["clamped"] += 1
            self._totals["clamped"] += 1
            self.get_logger().warning(
                "command beyond the stable range clamped to "
                + ", ".join(f"{a}={g.rate_rad_s:.6g}" for a, g in zip(AXES, s, strict=True))
                + " rad/s",
                throttle_duration_sec=_THROTTLE_S,
            )
        if self._truth_ns is None:
            self._truth_ns = stamp_ns  # a truth input's silence counts from the first sample
        self._last_axes = s

    def _publish_diagnostics_axes(self, unit: ThreeAxisGyro) -> None:
        s = self._last_axes
        if self._have_command or self._profile.kind == "none":
            source = self._input_topic
        else:
            source = f"profile {self._profile.kind}"
        warnings, age_s = self._truth_watch()
        per_axis = [
            diagnose(
                op,
                s[i].rate_rad_s if s is not None else 0.0,
                noise=self.noise,
                mode_match=bool(self.config["mode_match"]),
                clamped=s is not None and s[i].clamped and self._counts["clamped"] > 0,
                dropped_commands=self._counts["dropped"] if i == 0 else 0,  # the unit's input
                invalid_estimates=self._invalid_axes[i],
                warnings=warnings if i == 0 else (),
            )
            for i, op in enumerate(unit.setup.ops)
        ]
        d = diagnose_axes(
            per_axis,
            unit.setup,
            estimates_rad_s=None if s is None else tuple(g.rate_estimate_rad_s for g in s),
            extra=self._sim_values(
                source,
                s.x.rate_estimate_rad_s if s else None,
                THREE_AXES,
                s.temperature_k if s else None,
                age_s,
            )
            + list(
                error_budget_values(unit.setup.ops[0], self.noise, self.thermal, self.temperature)
            ),
        )
        for k in self._counts:
            self._counts[k] = 0
        self._invalid_axes = [0, 0, 0]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [to_status(d, self._diag_name)]
        self._pub_diag.publish(msg)
