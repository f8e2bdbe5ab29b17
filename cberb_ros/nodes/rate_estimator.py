"""rate_estimator: spin rate from measured modal frequencies, as a sensor_msgs/Imu.

Subscribes ``modal_frequencies`` (x lower Hz, y upper Hz, z whirl sign), publishes
``rate_estimate`` with the same header. With ``follow_simulator`` it copies a running
gyro_sim's live bias and noise parameters (start-up query, then ``/parameter_events``), so
both invert at the same operating point. See docs/nodes.md.

This module stays light so that the console script handles Ctrl-C from the first moment;
the node lives in ``_rate_estimator_node`` and is re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._startup import node_entry

if TYPE_CHECKING:
    from ._rate_estimator_node import RateEstimatorNode

__all__ = ["RateEstimatorNode", "main"]
main, __getattr__ = node_entry(
    "cberb_ros.nodes._rate_estimator_node", "RateEstimatorNode", "rate_estimator"
)

if __name__ == "__main__":
    raise SystemExit(main())
