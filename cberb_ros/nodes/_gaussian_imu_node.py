"""The gaussian_imu node: a gz-sensors Gaussian gyroscope on the truth's body rate.

Subscribes ``truth/imu`` and publishes one ``imu/data_raw`` (sensor_msgs/Imu) per message,
with the same header: the angular velocity plus gz-sensors' white noise, turn-on bias and
Gauss-Markov bias (``cberb_ros.robot.gaussian_imu``), its covariance ``stddev^2`` on the
diagonal (as gz-sensors reports it). Like gyro_sim, it provides no orientation and no
acceleration (covariance element 0 at -1, REP 145). See docs/nodes.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sensor_msgs.msg import Imu

from ..interfaces import NS_PER_S
from ..robot.gaussian_imu import GaussianGyro
from ..robot.settings import GAUSSIAN_IMU_NODE, gaussian_noise_from, robot_for_node
from ._common import INPUT_QOS, SENSOR_QOS
from ._robot_common import (
    CountsDiagnostics,
    SettingsNode,
    set_vector,
    stamp_ns_of,
    unmeasured,
    vector_of,
)

__all__ = ["GaussianImuNode"]

_THROTTLE_S = 5.0


class GaussianImuNode(SettingsNode):
    """The baseline IMU of the robot-stack demo. Keyword arguments go to rclpy.node.Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(GAUSSIAN_IMU_NODE, robot_for_node(GAUSSIAN_IMU_NODE), **kwargs)
        self.noise = gaussian_noise_from(self.config)
        self.gyro = GaussianGyro(self.noise, seed=int(self.config["seed"]))
        self._last_ns: int | None = None
        self.counts = {"published": 0, "dropped": 0}
        self._out = Imu()
        unmeasured(self._out, orientation=True, acceleration=True)
        for i in range(3):
            self._out.angular_velocity_covariance[4 * i] = self.noise.stddev_rad_s**2
        self._pub = self.create_publisher(Imu, "imu/data_raw", SENSOR_QOS)
        self._sub = self.create_subscription(Imu, "truth/imu", self._on_truth, INPUT_QOS)
        self._diagnostics = CountsDiagnostics(self, "Gaussian IMU", self.counts, ("dropped",))

    def _on_truth(self, msg: Imu) -> None:
        rate = vector_of(msg.angular_velocity)
        if not np.all(np.isfinite(rate)):
            self.counts["dropped"] += 1
            self.get_logger().warning(
                f"dropped truth/imu with angular_velocity {rate.tolist()!r}: not finite",
                throttle_duration_sec=_THROTTLE_S,
            )
            return
        stamp = stamp_ns_of(msg)
        # As gz-sensors: no time step on the first sample, nor when time goes back.
        last = self._last_ns
        dt = 0.0 if last is None or stamp <= last else (stamp - last) / NS_PER_S
        self._last_ns = stamp
        measured = self.gyro.step(rate, dt if math.isfinite(dt) else 0.0)
        out = self._out
        out.header = msg.header
        set_vector(out.angular_velocity, measured)
        self._pub.publish(out)
        self.counts["published"] += 1
