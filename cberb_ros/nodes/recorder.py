"""cberb record: the gyro topics, serialised as received, into a crash-tolerant rosbag2 bag.

Subscriptions are raw (``raw=True``): the recorder writes the bytes DDS delivered, never
deserialising. Each topic is subscribed once a publisher appears, with QoS adapted to the
publishers (reliable only if all are, transient-local only if all are) and their offered
profiles (``get_publishers_info_by_topic``) recorded in the bag. The operating point comes
from the publishing gyro_sim's parameters (``rcl_interfaces/srv/GetParameters``), or, when
the node offers no parameter service, from its ``/diagnostics`` values.

The pending chunk is flushed on every progress report (every ``progress_period_s``), so a
SIGKILL loses at most the messages since the last report; the report line says how many
messages are written and flushed (``written=N flushed=F``). SIGINT and SIGTERM finish the
bag cleanly.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ..bags.config import GyroConfig
from ..bags.errors import BagError
from ..bags.metadata import QosProfile
from ..bags.writer import BagWriter
from ..interfaces import (
    AXIS_FREQUENCIES,
    DIAGNOSTICS,
    GYRO_SIM_NODE,
    IMU_DATA_RAW,
    MODAL_FREQUENCIES,
    NS_PER_S,
    RECORD_TOPICS,
    absent_layout,
)
from ..sensor.settings import GYRO_SIM, for_node, values_from_diagnostics
from ._startup import stop_signals

__all__ = ["RecorderNode", "record"]

KEY_PARAMETERS_FROM = "cberb_ros.parameters_from"
_INFINITE_NS = 2**63 - 1
_DISCOVERY_PERIOD_S = 0.2
# gyro_sim's parameter service normally answers within a second of its topics appearing;
# after this long the recorder falls back to the diagnostics.
_PARAMETER_TIMEOUT_S = 5.0
_CONFIG_NODES_TOPICS = (MODAL_FREQUENCIES, *AXIS_FREQUENCIES, IMU_DATA_RAW)
DEFAULT_GYRO_NODE = GYRO_SIM_NODE
# At the end of a short recording the parameter answer may still be on its way.
_FINAL_CONFIG_WAIT_S = 3.0


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``.

    Raises:
        BagError: The package is not installed.
    """
    pkg, _, name = msgtype.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        msg = f"message type {msgtype!r} is not installed for rclpy"
        raise BagError(msg) from None


def _duration_ns(d: Any) -> int | None:
    ns = int(d.nanoseconds)
    return None if ns >= _INFINITE_NS or ns < 0 else ns


def offered_profile(qos: QoSProfile) -> QosProfile:
    """A discovered publisher's QoS as rosbag2 records it."""

    def name(value: Any) -> str:
        return str(value.name).lower()

    return QosProfile(
        history=name(qos.history),
        depth=int(qos.depth),
        reliability=name(qos.reliability),
        durability=name(qos.durability),
        deadline_ns=_duration_ns(qos.deadline),
        lifespan_ns=_duration_ns(qos.lifespan),
        liveliness=name(qos.liveliness),
        liveliness_lease_duration_ns=_duration_ns(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def adapted_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """The subscription QoS that receives from every offered profile (as rosbag2 adapts)."""
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _parameter_value(value: Any) -> Any:
    t = value.type
    if t == ParameterType.PARAMETER_BOOL:
        return bool(value.bool_value)
    if t == ParameterType.PARAMETER_INTEGER:
        return int(value.integer_value)
    if t == ParameterType.PARAMETER_DOUBLE:
        return float(value.double_value)
    if t == ParameterType.PARAMETER_STRING:
        return str(value.string_value)
    if t == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return [float(v) for v in value.double_array_value]
    return None


class RecorderNode(Node):
    """Raw subscriptions to the wanted topics, written to ``writer`` as they arrive."""

    def __init__(
        self,
        writer: BagWriter,
        topics: Sequence[str],
        *,
        command: str = "",
        context: Context | None = None,
    ) -> None:
        super().__init__(f"cberb_recorder_{os.getpid()}", context=context)
        self.writer = writer
        self.wanted = list(dict.fromkeys(topics))
        self.command = command
        self.counts: dict[str, int] = {}
        self.first_message_ns: int | None = None
        self.config_source = "none"
        self._subs: dict[str, Any] = {}
        self._param_clients: dict[str, Any] = {}
        self._param_future: Future | None = None
        self._param_future_t = 0.0
        self._param_deadline: float | None = None
        self._param_node = ""
        self._config_done = False
        self._diag_values: dict[str, str] = {}
        self._warned: set[str] = set()
        self._add_parameter_node(DEFAULT_GYRO_NODE)
        self.create_timer(_DISCOVERY_PERIOD_S, self._discover)

    # Discovery ------------------------------------------------------------------------------
    def _discover(self) -> None:
        for topic in self.wanted:
            if topic not in self._subs:
                self._try_subscribe(topic)
        if not self._config_done:
            self._fetch_config()

    def _try_subscribe(self, topic: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return
        types = {i.topic_type for i in infos}
        msgtype = sorted(types)[0]
        if len(types) > 1 and topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(f"{topic}: publishers of several types {sorted(types)}")
        try:
            cls = message_class(msgtype)
            offered = [i.qos_profile for i in infos if i.topic_type == msgtype]
            type_hash = str(infos[0].topic_type_hash)
            self.writer.add_topic(
                topic,
                msgtype,
                qos=[offered_profile(q) for q in offered],
                type_hash=type_hash if type_hash.startswith("RIHS01_") else None,
            )
        except BagError as exc:
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().error(f"not recording {topic}: {exc}")
            return
        self.counts[topic] = 0
        write = self.writer.write
        counts = self.counts

        def on_message(payload: bytes, info: Any) -> None:
            stamp = int(info.get("received_timestamp") or time.time_ns())
            write(topic, stamp, payload)
            counts[topic] += 1
            if self.first_message_ns is None:
                self.first_message_ns = stamp

        def on_diagnostics(payload: bytes, info: Any) -> None:
            on_message(payload, info)
            if not self._config_done:
                self._remember_diagnostics(payload, cls)

        callback = on_diagnostics if topic == DIAGNOSTICS else on_message
        self._subs[topic] = self.create_subscription(
            cls, topic, callback, adapted_qos(offered), raw=True
        )
        if not self._param_node:
            self._choose_parameter_node(topic, infos)

    # Operating point ------------------------------------------------------------------------
    def _choose_parameter_node(self, topic: str, infos: Sequence[Any]) -> None:
        if not topic.endswith(_CONFIG_NODES_TOPICS):
            return
        info = infos[0]
        ns = info.node_namespace.rstrip("/")
        self._add_parameter_node(f"{ns}/{info.node_name}", preferred=True)

    def _add_parameter_node(self, fqn: str, *, preferred: bool = False) -> None:
        if preferred:
            self._param_node = fqn
            self._param_deadline = time.monotonic() + _PARAMETER_TIMEOUT_S
        if fqn not in self._param_clients:
            self._param_clients[fqn] = self.create_client(GetParameters, f"{fqn}/get_parameters")

    def _fetch_config(self) -> None:
        if self._param_future is not None:
            if time.monotonic() - self._param_future_t < _PARAMETER_TIMEOUT_S:
                return
            self._param_future = None  # no answer: ask again
        names = [s.name for s in for_node(GYRO_SIM)]
        # The publishing node first, then the default gyro_sim name (its client was made at
        # start-up, so its service is usually matched by the time the topics are).
        order = sorted(self._param_clients, key=lambda n: n != self._param_node)
        for fqn in order:
            client = self._param_clients[fqn]
            if not client.service_is_ready():
                continue
            future = client.call_async(GetParameters.Request(names=names))
            self._param_future = future
            self._param_future_t = time.monotonic()

            def done(f: Future, fqn: str = fqn) -> None:
                self._param_future = None
                response = f.result()
                if response is None:
                    return
                params = {
                    n: _parameter_value(v)
                    for n, v in zip(names, response.values, strict=False)
                    if v.type != ParameterType.PARAMETER_NOT_SET
                }
                params = {k: v for k, v in params.items() if v is not None}
                if "vdc_sense" not in params:
                    self._param_clients.pop(fqn, None)  # not a gyro node: ask elsewhere
                    return
                self._store_config(params, f"parameters of {fqn}")

            future.add_done_callback(done)
            return
        if self._param_deadline is not None and time.monotonic() > self._param_deadline:
            self._config_from_diagnostics()

    def wait_for_config(self, executor: Any, timeout_s: float) -> None:
        """Keep spinning (and recording) until the operating point is known, or timeout."""
        deadline = time.monotonic() + timeout_s
        while not self._config_done and time.monotonic() < deadline and self._param_clients:
            executor.spin_once(timeout_sec=0.05)
        if not self._config_done:
            self._config_from_diagnostics()

    def _remember_diagnostics(self, payload: bytes, cls: Any) -> None:
        try:
            msg = deserialize_message(payload, cls)
        except Exception:  # a foreign diagnostics message: nothing to learn
            return
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            ours = not self._param_node or status.name.startswith(self._param_node + ":")
            if ours and "vdc_sense_v" in values and "mode_match" in values:
                self._diag_values = values

    def _config_from_diagnostics(self) -> None:
        if not self._diag_values:
            return
        params = values_from_diagnostics(self._diag_values)
        self._store_config(
            params,
            f"/diagnostics of {self._param_node or 'gyro_sim'} (device, noise "
            "densities and seed: defaults)",
        )

    def _store_config(self, params: dict[str, Any], source: str) -> None:
        try:
            config = GyroConfig.from_parameters(params, source="record", command=self.command)
        except BagError as exc:
            self.get_logger().error(f"cannot record the operating point: {exc}")
            self._config_done = True
            return
        for key, value in config.custom_data().items():
            self.writer.set_custom_data(key, value)
        self.writer.set_custom_data(KEY_PARAMETERS_FROM, source)
        self.config_source = source
        self._config_done = True


def _duration_over(node: RecorderNode, started: float, duration_s: float, wait_s: float) -> bool:
    """``duration_s`` after the first message, or ``wait_s`` after the start while none came."""
    if node.first_message_ns is None:
        return time.monotonic() - started >= wait_s
    return time.time_ns() - node.first_message_ns >= duration_s * NS_PER_S


def record(
    output: str | Path,
    *,
    topics: Sequence[str] = RECORD_TOPICS,
    duration_s: float | None = None,
    wait_s: float | None = None,
    progress_period_s: float = 0.5,
    command: str = "",
    stream: TextIO | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Record ``topics`` into a new bag until SIGINT/SIGTERM or ``duration_s`` of messages.

    Args:
        output: Bag directory to create; it must not exist.
        topics: Absolute topic names.
        duration_s: Stop this long after the first message, or this long after the start
            while nothing has arrived (an empty bag); None: until a signal.
        wait_s: With ``duration_s``: how long to wait for a first message (default: as long
            as ``duration_s``).
        progress_period_s: Flush and report interval.
        command: The command line, stored in the bag.
        stream: Where the progress lines go (default: stderr).
        should_stop: Polled between callbacks; True ends the recording (tests).

    Raises:
        BagError: ``output`` exists or cannot be created.
    """
    out = stream if stream is not None else sys.stderr
    # Exits in reverse order: the signal handlers are restored, then the bag is finished.
    with BagWriter(output) as writer, stop_signals() as stop:
        context = Context()
        node: RecorderNode | None = None
        started = time.monotonic()
        tty = out.isatty()
        try:
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
            node = RecorderNode(writer, topics, command=command, context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            next_report = time.monotonic() + progress_period_s

            def report(final: bool = False) -> None:
                writer.flush()
                first_ns = node.first_message_ns
                elapsed = (time.time_ns() - first_ns) / NS_PER_S if first_ns else 0.0
                line = (
                    f"cberb record: {writer.path}: written={writer.message_count} "
                    f"flushed={writer.flushed_message_count} "
                    f"topics={sum(1 for n in node.counts.values() if n)}/"
                    f"{len(node.wanted)} recording={elapsed:.1f}s"
                )
                out.write(("\r" + line + ("\n" if final else "")) if tty else line + "\n")
                out.flush()

            while stop.name is None and not (should_stop and should_stop()):
                executor.spin_once(timeout_sec=0.05)
                now = time.monotonic()
                if now >= next_report:
                    report()
                    next_report = now + progress_period_s
                if duration_s is not None and _duration_over(
                    node, started, duration_s, duration_s if wait_s is None else wait_s
                ):
                    break
            node.wait_for_config(executor, _FINAL_CONFIG_WAIT_S)
            report(final=True)
            executor.remove_node(node)
            counts = dict(node.counts)
            config_source = node.config_source
            first = node.first_message_ns
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
    return {
        "output": str(writer.path),
        "messages": counts,
        "message_count": sum(counts.values()),
        "missing_topics": [t for t in topics if t not in counts and t not in absent_layout(counts)],
        "recording_s": (time.time_ns() - first) / NS_PER_S if first else 0.0,
        "elapsed_s": time.monotonic() - started,
        "operating_point_from": config_source,
        "has_operating_point": config_source != "none",
        "stopped_by": stop.name or ("duration" if duration_s is not None else "caller"),
    }
