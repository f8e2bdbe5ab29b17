"""truth_imu: the ideal IMU of a scripted rigid-body trajectory (``truth/imu``).

See docs/nodes.md. This module stays light so that the console script handles Ctrl-C from
the first moment; the node lives in ``_truth_imu_node`` and is re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._startup import node_entry

if TYPE_CHECKING:
    from ._truth_imu_node import TruthImuNode

__all__ = ["TruthImuNode", "main"]
main, __getattr__ = node_entry("cberb_ros.nodes._truth_imu_node", "TruthImuNode", "truth_imu")

if __name__ == "__main__":
    raise SystemExit(main())
