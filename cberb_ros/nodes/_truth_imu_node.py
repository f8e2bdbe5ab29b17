"""The truth_imu node: the ideal IMU of a scripted rigid-body trajectory, as a simulator's.

Publishes ``truth/imu`` (sensor_msgs/Imu: orientation body to world in ENU, body angular
velocity, specific force with gravity, REP 103/145; covariances zero: exact) on a regular
grid of the node clock. See docs/nodes.md.
"""

from __future__ import annotations

from typing import Any

from sensor_msgs.msg import Imu

from ..interfaces import NS_PER_S, period_ns
from ..robot.settings import TRUTH_IMU_NODE, robot_for_node
from ..robot.trajectory import TrajectoryState, standard_trajectory
from ._common import SENSOR_QOS, stamp_from_ns
from ._robot_common import SettingsNode, set_quaternion, set_vector

__all__ = ["TruthImuNode"]

# A tick this late restarts the sample grid instead of back-filling every missed sample.
_MAX_CATCH_UP_NS = NS_PER_S // 2


class TruthImuNode(SettingsNode):
    """The truth of the robot-stack demo. Keyword arguments go to rclpy.node.Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(TRUTH_IMU_NODE, robot_for_node(TRUTH_IMU_NODE), **kwargs)
        cfg = self.config
        self.trajectory = standard_trajectory(
            float(cfg["trajectory_duration"]), speed_m_s=float(cfg["speed"])
        )
        self._period = period_ns(float(cfg["publish_rate"]))
        self._frame = str(cfg["frame_id"])
        self._wait_for = int(cfg["start_subscribers"])
        self._t0_ns: int | None = None
        self._next_ns: int | None = None
        self.counts = {"published": 0}
        self._pub = self.create_publisher(Imu, "truth/imu", SENSOR_QOS)
        self._timer = self.create_timer(self._period / NS_PER_S, self._tick)

    @property
    def motion_start_ns(self) -> int | None:
        """The stamp at which the trajectory's time 0 fell (None: still holding)."""
        return self._t0_ns

    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        nxt = self._next_ns
        if nxt is None or now < nxt - self._period or now - nxt > _MAX_CATCH_UP_NS:
            nxt = now
        if self._t0_ns is None and self._pub.get_subscription_count() >= self._wait_for:
            self._t0_ns = nxt
        stamps = []
        while nxt <= now:
            stamps.append(nxt)
            nxt += self._period
        self._next_ns = nxt
        if not stamps:
            return
        if self._t0_ns is None:
            times = [-1.0] * len(stamps)  # holding the initial attitude
        else:
            times = [(s - self._t0_ns) / NS_PER_S for s in stamps]
        state = self.trajectory.at(times)
        for i, stamp in enumerate(stamps):
            self._pub.publish(self._message(stamp, state, i))
        self.counts["published"] += len(stamps)

    def _message(self, stamp_ns: int, state: TrajectoryState, i: int) -> Imu:
        msg = Imu()
        msg.header.stamp = stamp_from_ns(stamp_ns)
        msg.header.frame_id = self._frame
        set_quaternion(msg.orientation, state.orientation[i])
        set_vector(msg.angular_velocity, state.angular_velocity_rad_s[i])
        set_vector(msg.linear_acceleration, state.specific_force_m_s2[i])
        return msg
