"""ahrs_filter: the Fusion AHRS on ``imu/data_raw`` and the truth accelerometer (``imu/data``).

See docs/nodes.md. This module stays light so that the console script handles Ctrl-C from
the first moment; the node lives in ``_ahrs_filter_node`` and is re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._startup import node_entry

if TYPE_CHECKING:
    from ._ahrs_filter_node import AhrsFilterNode

__all__ = ["AhrsFilterNode", "main"]
main, __getattr__ = node_entry("cberb_ros.nodes._ahrs_filter_node", "AhrsFilterNode", "ahrs_filter")

if __name__ == "__main__":
    raise SystemExit(main())
