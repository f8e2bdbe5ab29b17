"""The ahrs_filter node: the Fusion AHRS on a gyro's ``imu/data_raw`` and the truth's accelerometer.

Subscribes ``imu/data_raw`` with SensorDataQoS (the gyro: gyro_sim's or gaussian_imu's
carry no accelerometer, covariance element 0 at -1) and ``truth/imu`` (the accelerometer:
the truth's specific force, paired with each gyro sample by the nearest stamp within
``pairing_tolerance``); publishes ``imu/data`` (sensor_msgs/Imu: the filter's orientation,
body to world in ENU, the gyro's angular velocity and the accelerometer used), one per gyro
sample, with the gyro's header. See docs/nodes.md.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from ..interfaces import NS_PER_S
from ..model.errors import CberbError
from ..robot.attitude import AttitudeFilter, FilterUnavailable
from ..robot.settings import AHRS_FILTER_NODE, robot_for_node
from ._common import SENSOR_QOS
from ._robot_common import (
    CountsDiagnostics,
    SettingsNode,
    quaternion_of,
    set_quaternion,
    set_vector,
    stamp_ns_of,
    unmeasured,
    vector_of,
)
from .errors import StartupError

__all__ = ["AhrsFilterNode"]

_THROTTLE_S = 5.0
_TRUTH_KEPT = 400  # truth samples kept for pairing (2 s at 200 Hz)


class AhrsFilterNode(SettingsNode):
    """An attitude filter consuming a gyro. Keyword arguments go to rclpy.node.Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(AHRS_FILTER_NODE, robot_for_node(AHRS_FILTER_NODE), **kwargs)
        cfg = self.config
        try:
            AttitudeFilter(100.0)  # imufusion is there (a clear start-up error if not)
        except FilterUnavailable as exc:
            raise StartupError(str(exc)) from None
        self._gain = float(cfg["gain"])
        self._align = bool(cfg["align_from_truth"])
        self._tolerance_ns = round(float(cfg["pairing_tolerance"]) * NS_PER_S)
        self._truth: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=_TRUTH_KEPT)
        self._filter: AttitudeFilter | None = None
        self._first: tuple[int, np.ndarray | None] | None = None
        self._last_ns: int | None = None
        self._nominal_ns = 0
        # dropped: not finite; unpaired: no truth accelerometer within the tolerance; gaps: a
        # time step over 1.5 the first one (samples lost on the way); out_of_order: stamps
        # not after the previous one.
        self.counts = {"published": 0, "dropped": 0, "unpaired": 0, "gaps": 0, "out_of_order": 0}
        self._out = Imu()
        self._pub = self.create_publisher(Imu, "imu/data", SENSOR_QOS)
        self._sub_truth = self.create_subscription(
            Imu, "truth/imu", self._on_truth, qos_profile_sensor_data
        )
        self._sub_gyro = self.create_subscription(
            Imu, "imu/data_raw", self._on_gyro, qos_profile_sensor_data
        )
        self._diagnostics = CountsDiagnostics(
            self, "attitude filter", self.counts, ("dropped", "unpaired", "gaps", "out_of_order")
        )

    def _on_truth(self, msg: Imu) -> None:
        accel = vector_of(msg.linear_acceleration)
        q = quaternion_of(msg.orientation)
        if np.all(np.isfinite(accel)) and np.all(np.isfinite(q)):
            self._truth.append((stamp_ns_of(msg), accel, q))

    def _paired(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The truth's (accelerometer, orientation) nearest this stamp, within tolerance."""
        best: tuple[int, np.ndarray, np.ndarray] | None = None
        for entry in reversed(self._truth):
            if best is not None and abs(entry[0] - stamp_ns) > abs(best[0] - stamp_ns):
                break  # the stamps increase: further back only gets further away
            best = entry
        if best is None or abs(best[0] - stamp_ns) > self._tolerance_ns:
            return None
        return best[1], best[2]

    def _on_gyro(self, msg: Imu) -> None:
        gyro = vector_of(msg.angular_velocity)
        if not np.all(np.isfinite(gyro)):
            self.counts["dropped"] += 1
            self.get_logger().warning(
                f"dropped imu/data_raw with angular_velocity {gyro.tolist()!r}: not finite",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        stamp = stamp_ns_of(msg)
        if self._last_ns is not None and stamp <= self._last_ns:
            self.counts["out_of_order"] += 1
            return
        truth = self._paired(stamp)
        if self._filter is None:
            if self._first is None:
                if self._align and truth is None:
                    return  # no truth yet to align to: wait for it
                self._first = (stamp, truth[1] if truth is not None else None)
                self._last_ns = stamp
                return
            first_ns, q0 = self._first
            self._nominal_ns = stamp - first_ns
            try:
                self._filter = AttitudeFilter(NS_PER_S / (stamp - first_ns), gain=self._gain)
                if self._align and q0 is not None:
                    self._filter.align(q0)
            except CberbError as exc:
                self.get_logger().error(" ".join(str(exc).split()))
                return
        accel = np.zeros(3)
        if truth is None:
            self.counts["unpaired"] += 1
        else:
            accel = truth[0]
        assert self._last_ns is not None
        if 2 * (stamp - self._last_ns) > 3 * self._nominal_ns:
            self.counts["gaps"] += 1
        dt = (stamp - self._last_ns) / NS_PER_S
        self._last_ns = stamp
        q = self._filter.update(gyro, accel, dt)
        out = self._out
        out.header = msg.header
        set_quaternion(out.orientation, q)
        out.angular_velocity = msg.angular_velocity
        out.angular_velocity_covariance = msg.angular_velocity_covariance
        set_vector(out.linear_acceleration, accel)
        if truth is None:
            unmeasured(out, orientation=False, acceleration=True)
        else:
            out.linear_acceleration_covariance[0] = 0.0
        self._pub.publish(out)
        self.counts["published"] += 1
