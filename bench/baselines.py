"""Bare rclpy nodes: the baselines that the node benchmarks divide by.

    python bench/baselines.py timer --rate 1000 --executor events-future-1s
    python bench/baselines.py republish --executor events-future-1s
    python bench/baselines.py republish --axes --executor events-future-1s

``timer`` publishes one constant ``sensor_msgs/Imu`` on ``imu/data_raw`` from a timer, the
least a node publishing at that rate can do. With ``--follow`` it also subscribes
``spin_rate_cmd`` (``geometry_msgs/Vector3Stamped``), and each sample carries the latest
command's x in ``angular_velocity.x`` and the tick's system time in its stamp: the least a
node reflecting commands can do, the baseline for command-to-output latency. With
``--truth`` it subscribes ``truth/imu`` (``sensor_msgs/Imu``, best effort keep-last 1, as
gyro_sim's truth input) in the usual way, a callback per message, and each sample carries
the latest truth's angular velocity: the least a Python node following a 1 kHz truth does.
``republish`` subscribes ``modal_frequencies`` (``Vector3Stamped``) and publishes each
message as an ``Imu`` on ``rate_estimate``, header (stamp) copied, vector in
``angular_velocity``. With ``--axes`` it subscribes ``modal_frequencies/x``, ``/y``, ``/z``
and publishes one Imu when the three messages of a stamp have arrived (the least the
three-axis rate_estimator does: three callbacks and a join per sample).

QoS is the nodes' (cberb_ros.nodes._common, not imported to stay bare): outputs reliable
keep-last 100, ``modal_frequencies`` best effort keep-last 100, ``spin_rate_cmd`` best effort
keep-last 1. Remap topics with ``--ros-args -r a:=b``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import _measure


def _qos(reliable: bool, depth: int = 100) -> Any:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    r = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=r)


def timer_node(rate_hz: float, follow: bool, truth: bool = False) -> Any:
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    node = Node("bare_timer")
    pub = node.create_publisher(Imu, "imu/data_raw", _qos(True))
    msg = Imu()
    msg.header.frame_id = "imu"
    publish = pub.publish
    if truth:
        av = msg.angular_velocity

        def on_truth(t: Any) -> None:
            w = t.angular_velocity
            av.x, av.y, av.z = w.x, w.y, w.z

        node.create_subscription(Imu, "truth/imu", on_truth, _qos(False, depth=1))
    if not follow:
        node.create_timer(1.0 / rate_hz, lambda: publish(msg))
        return node

    import time

    from geometry_msgs.msg import Vector3Stamped

    av = msg.angular_velocity
    stamp = msg.header.stamp
    now = time.time_ns

    def on_cmd(cmd: Any) -> None:
        av.x = cmd.vector.x

    def on_timer() -> None:
        stamp.sec, stamp.nanosec = divmod(now(), 1_000_000_000)
        publish(msg)

    node.create_subscription(Vector3Stamped, "spin_rate_cmd", on_cmd, _qos(False, depth=1))
    node.create_timer(1.0 / rate_hz, on_timer)
    return node


def republish_node() -> Any:
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    node = Node("bare_republisher")
    pub = node.create_publisher(Imu, "rate_estimate", _qos(True))
    out = Imu()
    publish = pub.publish

    def on_msg(msg: Any) -> None:
        out.header = msg.header
        out.angular_velocity = msg.vector
        publish(out)

    node.create_subscription(Vector3Stamped, "modal_frequencies", on_msg, _qos(False))
    return node


def republish_axes_node() -> Any:
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    node = Node("bare_republisher")
    pub = node.create_publisher(Imu, "rate_estimate", _qos(True))
    out = Imu()
    publish = pub.publish
    seen: dict[tuple[int, int], int] = {}  # stamp -> messages of it so far

    def on_msg(msg: Any) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        count = seen.pop(key, 0) + 1
        if count < 3:
            seen[key] = count
            if len(seen) > 64:  # a lost message leaves its stamp behind
                seen.pop(next(iter(seen)))
            return
        out.header = msg.header
        out.angular_velocity = msg.vector
        publish(out)

    for a in "xyz":
        node.create_subscription(Vector3Stamped, f"modal_frequencies/{a}", on_msg, _qos(False))
    return node


def main(argv: list[str] | None = None) -> None:
    import rclpy

    argv = sys.argv[1:] if argv is None else argv
    ros_args = rclpy.utilities.remove_ros_args(["x", *argv])[1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="kind", required=True)
    p = sub.add_parser("timer")
    p.add_argument("--rate", type=float, default=1000.0, help="publish rate, Hz")
    p.add_argument("--follow", action="store_true", help="reflect spin_rate_cmd x, stamp ticks")
    p.add_argument("--truth", action="store_true", help="subscribe truth/imu, reflect its rate")
    _measure.add_executor_arg(p)
    p = sub.add_parser("republish")
    p.add_argument("--axes", action="store_true", help="modal_frequencies/x|y|z, one Imu a stamp")
    _measure.add_executor_arg(p)
    args = ap.parse_args(ros_args)
    rclpy.init(args=["x", *argv])
    if args.kind == "timer":
        node = timer_node(args.rate, args.follow, args.truth)
    else:
        node = republish_axes_node() if args.axes else republish_node()
    _measure.spin(node, args.executor)


if __name__ == "__main__":
    main()
