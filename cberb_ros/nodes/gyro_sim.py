"""gyro_sim: the CBERB FM gyroscope as a ROS 2 IMU (REP 145, REP 103).

Subscribes ``spin_rate_cmd`` (geometry_msgs/Vector3Stamped, rad/s in the sensor frame) or
runs a built-in profile; publishes ``modal_frequencies`` (x lower Hz, y upper Hz, z whirl
sign of the lower mode), ``imu/data_raw`` (sensor_msgs/Imu, the simulator's own FM rate
estimate on the sensitive axis) and ``/diagnostics``. See docs/nodes.md.

This module stays light so that the console script handles Ctrl-C from the first moment;
the node lives in ``_gyro_sim_node`` and is re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._startup import node_entry

if TYPE_CHECKING:
    from ._gyro_sim_node import GyroSimNode

__all__ = ["GyroSimNode", "main"]
main, __getattr__ = node_entry("cberb_ros.nodes._gyro_sim_node", "GyroSimNode", "gyro_sim")

if __name__ == "__main__":
    raise SystemExit(main())
