"""gaussian_imu: a gz-sensors Gaussian gyroscope on ``truth/imu`` (``imu/data_raw``).

See docs/nodes.md. This module stays light so that the console script handles Ctrl-C from
the first moment; the node lives in ``_gaussian_imu_node`` and is re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._startup import node_entry

if TYPE_CHECKING:
    from ._gaussian_imu_node import GaussianImuNode

__all__ = ["GaussianImuNode", "main"]
main, __getattr__ = node_entry(
    "cberb_ros.nodes._gaussian_imu_node", "GaussianImuNode", "gaussian_imu"
)

if __name__ == "__main__":
    raise SystemExit(main())
