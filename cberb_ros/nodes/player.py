"""cberb play: publish a bag's messages back into ROS with their recorded spacing.

Messages go out serialised as recorded (no deserialisation), in log-time order, at their
original spacing divided by ``rate``; ``/clock`` (rosgraph_msgs/Clock) follows the bag's log
time so nodes with ``use_sim_time`` run on the recording's clock. Publishers use the
recorded offered QoS (reliability and durability of the first profile, keep-last 100).

The player node also declares the bag's gyro_sim parameters (read-only, same names), so a
``rate_estimator`` with ``simulator_node:=/cberb_player`` inverts at the bag's operating point
and a ``cberb record`` of the playback records it again.

With ``loop`` the bag restarts after its last message, the clock jumping back (as
``ros2 bag play --loop`` does). SIGINT and SIGTERM stop playback cleanly.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from ..bags.config import GyroConfig
from ..bags.errors import BagError
from ..bags.metadata import QosProfile
from ..bags.reader import BagReader
from ..interfaces import NS_PER_S
from ._startup import stop_signals
from .recorder import message_class

__all__ = ["PlayerNode", "Playback", "load_playback", "play"]

NODE_NAME = "cberb_player"
# /clock as rclpy's time source subscribes it: best effort, keep last 1.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class PlaybackError(BagError):
    """Bad play options (rate, topics)."""


class Playback:
    """A bag's messages merged into one log-time order, ready to publish."""

    def __init__(
        self,
        path: Path,
        topics: dict[str, tuple[str, tuple[QosProfile, ...]]],
        log_time_ns: np.ndarray,
        topic_index: np.ndarray,
        payloads: list[bytes],
        names: list[str],
        config: GyroConfig | None,
        truncation: str,
    ) -> None:
        self.path = path
        self.topics = topics
        self.log_time_ns = log_time_ns
        self.topic_index = topic_index
        self.payloads = payloads
        self.names = names
        self.config = config
        self.truncation = truncation

    def __len__(self) -> int:
        return len(self.payloads)


def load_playback(path: str | Path, topics: Sequence[str] | None = None) -> Playback:
    """Read the messages of ``topics`` (all when None) of a bag, merged by log time.

    Raises:
        BagError: Not a bag, unknown topic, or no messages to play.
    """
    with BagReader(path) as reader:
        names = list(reader.topics) if not topics else [_absolute(t) for t in topics]
        if unknown := [t for t in names if t not in reader.topics]:
            msg = f"{reader.path}: no topic {unknown} (topics: {sorted(reader.topics)})"
            raise PlaybackError(msg)
        raw = reader.read_messages(names)
        info = {n: (reader.topics[n].msgtype, reader.topics[n].offered_qos_profiles) for n in names}
        try:
            config: GyroConfig | None = GyroConfig.from_custom_data(reader.read_custom_data())
        except BagError:
            config = None
        truncation = "; ".join(str(t) for t in reader.truncations)
    log = np.concatenate([raw[n].log_time_ns for n in names]) if names else np.zeros(0, np.int64)
    idx = (
        np.concatenate([np.full(len(raw[n]), i, dtype=np.int32) for i, n in enumerate(names)])
        if names
        else np.zeros(0, np.int32)
    )
    payloads: list[bytes] = [p for n in names for p in raw[n].payloads]
    if not payloads:
        msg = f"{Path(path)}: no messages to play on {names}"
        raise PlaybackError(msg)
    order = np.argsort(log, kind="stable")
    return Playback(
        Path(path),
        info,
        log[order],
        idx[order],
        [payloads[i] for i in order.tolist()],
        names,
        config,
        truncation,
    )


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def _publisher_qos(profiles: Sequence[QosProfile]) -> QoSProfile:
    first = profiles[0] if profiles else QosProfile()
    reliable = first.reliability != "best_effort"
    latched = first.durability == "transient_local"
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class PlayerNode(Node):
    """Publishers for a playback, ``/clock``, and the bag's gyro parameters (read-only)."""

    def __init__(
        self, playback: Playback, *, clock: bool = True, context: Context | None = None
    ) -> None:
        super().__init__(NODE_NAME, context=context)
        self.publishers_by_index = []
        for name in playback.names:
            msgtype, profiles = playback.topics[name]
            cls = message_class(msgtype)
            self.publishers_by_index.append(
                self.create_publisher(cls, name, _publisher_qos(profiles))
            )
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS) if clock else None
        if playback.config is not None:
            for pname, value in playback.config.parameters().items():
                self.declare_parameter(
                    pname,
                    value,
                    ParameterDescriptor(
                        description=f"gyro_sim parameter of the bag {playback.path.name}",
                        read_only=True,
                    ),
                )

    def publish_clock(self, log_ns: int) -> None:
        if self.clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(int(log_ns), NS_PER_S)
            self.clock_pub.publish(msg)


def play(
    path: str | Path,
    *,
    rate: float = 1.0,
    loop: bool = False,
    topics: Sequence[str] | None = None,
    delay_s: float = 0.0,
    clock: bool = True,
    clock_hz: float = 100.0,
    should_stop: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Publish a bag's messages with their spacing divided by ``rate``.

    Raises:
        BagError: Not a bag, unknown topic, bad rate, or nothing to play.
    """
    if not (math.isfinite(rate) and rate > 0):
        msg = f"rate {rate!r}; allowed: a finite factor > 0 (1 = recorded speed)"
        raise PlaybackError(msg)
    if not (math.isfinite(delay_s) and delay_s >= 0):
        msg = f"delay {delay_s!r} s; allowed: >= 0"
        raise PlaybackError(msg)
    playback = load_playback(path, topics)
    with stop_signals() as stop:
        context = Context()
        node: PlayerNode | None = None
        counts = np.zeros(len(playback.names), dtype=np.int64)
        loops = 0
        started = time.monotonic()
        spinner: threading.Thread | None = None
        executor: SingleThreadedExecutor | None = None

        def stopped() -> bool:
            return stop.name is not None or bool(should_stop and should_stop())

        try:
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
            node = PlayerNode(playback, clock=clock, context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            # Parameter services answer from a background thread; publishing stays here.
            spinner = threading.Thread(target=executor.spin, daemon=True)
            spinner.start()
            _sleep_until(time.monotonic() + delay_s, stopped)
            pubs = node.publishers_by_index
            log = playback.log_time_ns
            idx = playback.topic_index.tolist()
            payloads = playback.payloads
            clock_step = int(NS_PER_S / clock_hz) if clock_hz > 0 else 0
            while not stopped():
                wall0 = time.monotonic()
                bag0 = int(log[0])
                due = (wall0 + (log - bag0) / (NS_PER_S * rate)).tolist()
                last_clock = -(2**62)
                for i in range(len(payloads)):
                    if stopped():
                        break
                    if due[i] > time.monotonic():
                        _sleep_until(due[i], stopped)
                        if stopped():
                            break
                    t = int(log[i])
                    if clock and t - last_clock >= clock_step:
                        node.publish_clock(t)
                        last_clock = t
                    pubs[idx[i]].publish(payloads[i])
                    counts[idx[i]] += 1
                else:
                    loops += 1
                    if loop:
                        continue
                break
            # Give subscribers a moment to take the last messages before the publishers vanish.
            _sleep_until(time.monotonic() + 0.2, lambda: False)
        finally:
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            if spinner is not None:
                spinner.join(timeout=2.0)
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
    span = int(playback.log_time_ns[-1] - playback.log_time_ns[0])
    return {
        "bag": str(playback.path),
        "published": {n: int(c) for n, c in zip(playback.names, counts, strict=True)},
        "message_count": int(counts.sum()),
        "loops_completed": loops,
        "rate": rate,
        "bag_duration_s": span / NS_PER_S,
        "elapsed_s": time.monotonic() - started,
        "clock": clock,
        "parameters_declared": playback.config is not None,
        "truncation": playback.truncation or None,
        "stopped_by": stop.name or ("caller" if should_stop and should_stop() else "end"),
    }


def _sleep_until(deadline: float, stopped: Callable[[], bool]) -> None:
    while not stopped():
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.05))
