"""Bare rclpy nodes: the baselines that the node benchmarks divide by.

    python bench/baselines.py timer --rate 1000 --executor events-future
    python bench/baselines.py republish --executor events-future

``timer`` publishes one constant ``sensor_msgs/Imu`` on ``imu/data_raw`` from a timer, the
least a node publishing at that rate can do. ``republish`` subscribes ``modal_frequencies``
(``geometry_msgs/Vector3Stamped``) and publishes each message as an ``Imu`` on
``rate_estimate`` with the header (stamp) copied and the vector in ``angular_velocity``.

QoS matches the nodes under test: reliable, keep last 10 (``--qos sensor`` for best effort).
Remap topics with ``--ros-args -r from:=to`` as for any node.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import _measure


def _qos(name: str) -> Any:
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data if name == "sensor" else 10


def timer_node(rate_hz: float, qos: str) -> Any:
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    node = Node("bare_timer")
    pub = node.create_publisher(Imu, "imu/data_raw", _qos(qos))
    msg = Imu()
    msg.header.frame_id = "imu"
    publish = pub.publish
    node.create_timer(1.0 / rate_hz, lambda: publish(msg))
    return node


def republish_node(qos: str) -> Any:
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    node = Node("bare_republisher")
    pub = node.create_publisher(Imu, "rate_estimate", _qos(qos))
    out = Imu()
    publish = pub.publish

    def on_msg(msg: Any) -> None:
        out.header = msg.header
        out.angular_velocity = msg.vector
        publish(out)

    node.create_subscription(Vector3Stamped, "modal_frequencies", on_msg, _qos(qos))
    return node


def main(argv: list[str] | None = None) -> None:
    import rclpy

    argv = sys.argv[1:] if argv is None else argv
    ros_args = rclpy.utilities.remove_ros_args(["x", *argv])[1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="kind", required=True)
    p = sub.add_parser("timer")
    p.add_argument("--rate", type=float, default=1000.0, help="publish rate, Hz")
    p.add_argument("--qos", choices=("default", "sensor"), default="default")
    _measure.add_executor_arg(p)
    p = sub.add_parser("republish")
    p.add_argument("--qos", choices=("default", "sensor"), default="default")
    _measure.add_executor_arg(p)
    args = ap.parse_args(ros_args)
    rclpy.init(args=["x", *argv])
    node = timer_node(args.rate, args.qos) if args.kind == "timer" else republish_node(args.qos)
    _measure.spin(node, args.executor)


if __name__ == "__main__":
    main()
