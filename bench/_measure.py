"""Measurement helpers for the node benchmarks: helper processes, process control, statistics.

Run as a script, this module is one of three small helper processes, each a bare rclpy node
that records what it sees and writes an ``.npz`` file when it is stopped with SIGINT:

    python bench/_measure.py listen  --topic imu/data_raw --type imu --out L.npz
    python bench/_measure.py command --rate 1000 --hold-ms 10 --out C.npz
    python bench/_measure.py feed    --rate 2000 --out F.npz
    python bench/_measure.py feed    --rate 1000 --axes --out F.npz   # modal_frequencies/x|y|z

``listen`` prints ``READY`` on stdout at its first message, so the orchestrator can wait
for discovery with a deadline and only then open the measurement window.

Imported (by ``bench_nodes.py``), it provides process control that always kills what it
started, CPU sampling over a window (psutil, whole process, all threads), and the
statistics. Importing it does not import rclpy; the helper roles import it lazily.

All times are integer nanoseconds of the system clock (``time.time_ns()``), the clock
ROS uses for header stamps, so stamps and receipt times from different processes compare.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

EXECUTORS = ("single", "multi", "events", "events-future", "events-future-1s", "events-once-1s")
# Cheapest on evidence (docs/benchmarks_nodes.md): the helper processes use it.
HELPER_EXECUTOR = "events-future-1s"


# --------------------------------------------------------------------------------------
# Spinning (imported by baselines.py too)
# --------------------------------------------------------------------------------------


def spin(node: Any, executor: str) -> None:
    """Spin ``node`` until SIGINT/SIGTERM (rclpy's handlers) with the named executor.

    ``single``: ``SingleThreadedExecutor.spin()``; ``multi``: ``MultiThreadedExecutor.spin()``;
    ``events``: ``rclpy.experimental.EventsExecutor.spin()``; ``events-future``: the same
    executor spun on a future that never completes, without a timeout;
    ``events-future-1s``: the same with ``timeout_sec=1.0`` in a loop; ``events-once-1s``:
    ``spin_once(timeout_sec=1.0)`` in a loop. In this rclpy (9.1.2) ``events`` and
    ``events-future`` poll (a core at 100 %) and ignore SIGINT; the timed variants wait.
    """
    import rclpy
    from rclpy.executors import (
        ExternalShutdownException,
        MultiThreadedExecutor,
        SingleThreadedExecutor,
    )
    from rclpy.task import Future

    if executor == "single":
        ex: Any = SingleThreadedExecutor()
    elif executor == "multi":
        ex = MultiThreadedExecutor()
    elif executor.startswith("events"):
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor()
    else:
        raise ValueError(f"executor {executor!r} not in {EXECUTORS}")
    ex.add_node(node)
    ok = node.context.ok
    try:
        if executor == "events-future":
            ex.spin_until_future_complete(Future())
        elif executor == "events-future-1s":
            never: Future[None] = Future()
            while ok():
                ex.spin_until_future_complete(never, timeout_sec=1.0)
        elif executor == "events-once-1s":
            while ok():
                ex.spin_once(timeout_sec=1.0)
        else:
            ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def add_executor_arg(ap: argparse.ArgumentParser, default: str = HELPER_EXECUTOR) -> None:
    ap.add_argument("--executor", choices=EXECUTORS, default=default)


# --------------------------------------------------------------------------------------
# Helper roles (rclpy imported lazily)
# --------------------------------------------------------------------------------------


def command_value(k: int, lo: float, hi: float, n_levels: int) -> float:
    """Value of command level ``k``: ``n_levels`` distinct values in [lo, hi], visited in a
    scrambled order (step 37 modulo n) so that consecutive levels differ by a large step."""
    j = (k * 37) % n_levels
    return lo + (hi - lo) * j / (n_levels - 1)


def _role_listen(args: argparse.Namespace) -> None:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = Node("bench_listener")
    recv: list[int] = []
    stamp: list[int] = []
    xs: list[float] = []
    ys: list[float] = []
    zs: list[float] = []
    now = time.time_ns
    ready = [False]
    if args.type == "imu":
        from sensor_msgs.msg import Imu as Msg

        def vector_of(msg: Any) -> Any:
            return msg.angular_velocity
    else:
        from geometry_msgs.msg import Vector3Stamped as Msg

        def vector_of(msg: Any) -> Any:
            return msg.vector

    def cb(msg: Any) -> None:
        recv.append(now())
        s = msg.header.stamp
        stamp.append(s.sec * 1_000_000_000 + s.nanosec)
        v = vector_of(msg)
        xs.append(v.x)
        ys.append(v.y)
        zs.append(v.z)
        if not ready[0]:
            ready[0] = True
            print("READY", flush=True)

    # Best effort matches both reliable and best-effort publishers; a deep history keeps
    # a briefly descheduled listener from dropping samples.
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT
    )
    node.create_subscription(Msg, args.topic, cb, qos)
    try:
        spin(node, args.executor)
    finally:
        np.savez(
            args.out,
            recv_ns=np.asarray(recv, np.int64),
            stamp_ns=np.asarray(stamp, np.int64),
            x=np.asarray(xs),
            y=np.asarray(ys),
            z=np.asarray(zs),
        )


def _role_command(args: argparse.Namespace) -> None:
    """Publish ``spin_rate_cmd`` at ``--rate``; the value steps every ``--hold-ms``."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node

    rclpy.init()
    node = Node("bench_commander")
    pub = node.create_publisher(Vector3Stamped, args.topic, 100)
    period_s = 1.0 / args.rate
    hold = max(1, round(args.hold_ms * 1e-3 * args.rate))
    pub_ns: list[int] = []
    onset_ns: list[int] = []
    onset_value: list[float] = []
    msg = Vector3Stamped()
    msg.header.frame_id = "bench"
    tick = [0]
    now = time.time_ns

    def on_timer() -> None:
        i = tick[0]
        tick[0] = i + 1
        if i % hold == 0:
            value = command_value(i // hold, args.lo, args.hi, args.levels)
            setattr(msg.vector, args.axis, value)
            onset_value.append(value)
            t = now()
            onset_ns.append(t)
        else:
            t = now()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        pub.publish(msg)
        pub_ns.append(t)

    node.create_timer(period_s, on_timer)
    try:
        spin(node, args.executor)
    finally:
        np.savez(
            args.out,
            pub_ns=np.asarray(pub_ns, np.int64),
            onset_ns=np.asarray(onset_ns, np.int64),
            onset_value=np.asarray(onset_value),
        )


def feed_frequencies(n: int, vdc_sense: float = 5.0) -> NDArray[np.float64]:
    """Rows (lower_hz, upper_hz, whirl sign, rate) of the mode-matched default device (the
    nodes' default operating point) at ``n`` rates over ±20 rad/s."""
    from cberb_ros.model import (
        DeviceParameters,
        coupled_frequencies,
        mode_matched_point,
        whirl_sign,
    )

    op = mode_matched_point(DeviceParameters(), vdc_sense=vdc_sense)
    rates = np.linspace(-20.0, 20.0, n)
    sw = coupled_frequencies(op, rates)
    return np.stack([sw.lower_hz, sw.upper_hz, whirl_sign(op, rates), rates], axis=1)


def _role_truth(args: argparse.Namespace) -> None:
    """Publish the ideal ``truth/imu`` at ``--rate``, as a simulator's IMU: a body rate that
    changes every sample (three sines of different periods, within +-``--amplitude``) and
    gravity plus a small sway in the linear acceleration."""
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = Node("bench_truth")
    pub = node.create_publisher(Imu, args.topic, 100)
    pub_ns: list[int] = []
    msg = Imu()
    msg.header.frame_id = "base_link"
    msg.orientation.w = 1.0
    now = time.time_ns
    t0 = now()
    amp = args.amplitude
    w = (2 * math.pi / 1.3, 2 * math.pi / 0.7, 2 * math.pi / 2.9)

    def on_timer() -> None:
        t = now()
        s = (t - t0) * 1e-9
        av, la = msg.angular_velocity, msg.linear_acceleration
        av.x = amp * math.sin(w[0] * s)
        av.y = amp * math.sin(w[1] * s)
        av.z = amp * math.sin(w[2] * s)
        la.x = 0.3 * math.sin(w[1] * s)
        la.y = 0.3 * math.cos(w[0] * s)
        la.z = 9.80665
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        pub.publish(msg)
        pub_ns.append(t)

    node.create_timer(1.0 / args.rate, on_timer)
    try:
        spin(node, args.executor)
    finally:
        np.savez(args.out, pub_ns=np.asarray(pub_ns, np.int64))


def _role_feed(args: argparse.Namespace) -> None:
    """Publish ``modal_frequencies`` (x lower_hz, y upper_hz, z whirl) at ``--rate``, stamped
    with the publication time; the rows cycle through ``feed_frequencies``. With ``--axes``
    each tick publishes the row on ``<topic>/x``, ``/y`` and ``/z`` with one stamp (the
    three-axis unit of identical default devices); ``pub_ns`` has one entry per tick."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node

    table = feed_frequencies(args.levels).tolist()
    rclpy.init()
    node = Node("bench_feeder")
    topics = [f"{args.topic}/{a}" for a in "xyz"] if args.axes else [args.topic]
    publish = [node.create_publisher(Vector3Stamped, t, 100).publish for t in topics]
    pub_ns: list[int] = []
    msg = Vector3Stamped()
    msg.header.frame_id = "bench"
    tick = [0]
    now = time.time_ns
    n = len(table)

    def on_timer() -> None:
        i = tick[0]
        tick[0] = i + 1
        lo, hi, whirl, _ = table[i % n]
        v = msg.vector
        v.x = lo
        v.y = hi
        v.z = whirl
        t = now()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        for pub in publish:
            pub(msg)
        pub_ns.append(t)

    node.create_timer(1.0 / args.rate, on_timer)
    try:
        spin(node, args.executor)
    finally:
        np.savez(args.out, pub_ns=np.asarray(pub_ns, np.int64))


# --------------------------------------------------------------------------------------
# Process control
# --------------------------------------------------------------------------------------


@dataclass
class Child:
    """A started process, its log file and (optionally) its stdout pipe."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: str

    @property
    def pid(self) -> int:
        return self.popen.pid

    def log_tail(self, n: int = 15) -> str:
        with contextlib.suppress(OSError), open(self.log_path, errors="replace") as f:
            return "".join(f.readlines()[-n:])
        return ""


@dataclass
class Children:
    """Every process started through :meth:`start`; :meth:`close` kills them all.

    Each child gets its own session (process group) so that a console script and anything
    it spawns are stopped together. :meth:`close` is safe to call twice.
    """

    env: dict[str, str]
    log_dir: str
    started: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: Sequence[str], *, pipe_stdout: bool = False) -> Child:
        log_path = os.path.join(self.log_dir, f"{name}.log")
        log = open(log_path, "wb")  # noqa: SIM115 - closed when the child is reaped
        popen = subprocess.Popen(
            list(argv),
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if pipe_stdout else log,
            stderr=log,
            start_new_session=True,
        )
        log.close()  # the child holds its own descriptor
        child = Child(name, popen, log_path)
        self.started.append(child)
        return child

    def stop(self, child: Child, timeout_s: float = 5.0) -> int | None:
        """SIGINT the child's group, wait, then SIGKILL; returns its exit code."""
        p = child.popen
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout_s)
        # Reap any straggler left in the group (a console script's child, say).
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGKILL)
        if p.stdout is not None:
            p.stdout.close()
        return p.returncode

    def close(self) -> None:
        for child in reversed(self.started):
            with contextlib.suppress(Exception):
                self.stop(child, timeout_s=3.0)
        self.started.clear()


def wait_line(child: Child, token: str, deadline_s: float) -> bool:
    """Wait up to ``deadline_s`` for a stdout line starting with ``token``."""
    assert child.popen.stdout is not None
    fd = child.popen.stdout.fileno()
    end = time.monotonic() + deadline_s
    buf = b""
    while time.monotonic() < end:
        if child.popen.poll() is not None:
            return False
        r, _, _ = select.select([fd], [], [], max(0.0, min(0.2, end - time.monotonic())))
        if r:
            chunk = os.read(fd, 4096)
            if not chunk:
                return False
            buf += chunk
            if any(line.startswith(token.encode()) for line in buf.splitlines()):
                return True
    return False


@contextlib.contextmanager
def terminate_on_signal(children: Children) -> Iterator[None]:
    """Turn SIGTERM/SIGHUP into SystemExit so ``finally`` blocks kill the children."""

    def handler(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        children.close()
        for s, h in old.items():
            signal.signal(s, h)


# --------------------------------------------------------------------------------------
# Measurement and statistics
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CpuWindow:
    """CPU seconds (user + system, all threads) of one process over a wall-clock window."""

    wall_s: float
    cpu_s: float
    start_ns: int
    end_ns: int

    @property
    def percent(self) -> float:
        """Percent of one core."""
        return 100.0 * self.cpu_s / self.wall_s


def cpu_window(pids: Sequence[int], duration_s: float) -> tuple[dict[int, CpuWindow], float]:
    """Sample psutil ``cpu_times`` of each pid at the start and end of a window.

    Also returns the machine's busy share over the window (percent of all cores), to show
    how much else was running.
    """
    import psutil

    procs = {pid: psutil.Process(pid) for pid in pids}

    def snap() -> dict[int, float]:
        out = {}
        for pid, p in procs.items():
            t = p.cpu_times()
            out[pid] = t.user + t.system
        return out

    def busy() -> tuple[float, float]:
        t = psutil.cpu_times()
        total = sum(t)
        return total - t.idle - getattr(t, "iowait", 0.0), total

    c0, b0 = snap(), busy()
    w0, n0 = time.monotonic(), time.time_ns()
    time.sleep(duration_s)
    c1, b1 = snap(), busy()
    w1, n1 = time.monotonic(), time.time_ns()
    machine = 100.0 * (b1[0] - b0[0]) / max(1e-9, b1[1] - b0[1])
    return {pid: CpuWindow(w1 - w0, c1[pid] - c0[pid], n0, n1) for pid in pids}, machine


def percentiles(x: NDArray[Any], qs: Sequence[float] = (50.0, 99.0)) -> list[float]:
    if x.size == 0:
        return [float("nan")] * len(qs)
    return [float(v) for v in np.percentile(x, qs)]


def window(data: Any, start_ns: int, end_ns: int, key: str = "recv_ns") -> NDArray[np.bool_]:
    t = data[key]
    return (t >= start_ns) & (t < end_ns)


def rate_and_jitter(recv_ns: NDArray[np.int64], rate_hz: float, wall_s: float) -> dict[str, float]:
    """Achieved rate (samples per second of window) and |dt - 1/rate| of receipt times."""
    dt = np.diff(recv_ns) * 1e-9
    jit = np.abs(dt - 1.0 / rate_hz)
    p50, p99 = percentiles(jit)
    return {
        "n": int(recv_ns.size),
        "rate_hz": recv_ns.size / wall_s,
        "jitter_p50_ms": p50 * 1e3,
        "jitter_p99_ms": p99 * 1e3,
        "jitter_max_ms": float(jit.max()) * 1e3 if jit.size else float("nan"),
    }


def first_reflecting(
    onset_ns: NDArray[np.int64],
    onset_value: NDArray[np.float64],
    levels: NDArray[np.float64],
    recv_ns: NDArray[np.int64],
    out_value: NDArray[np.float64],
    tol: float,
) -> tuple[NDArray[np.int64], int]:
    """Index of the first output sample reflecting each command step (-1: none).

    Each output value is mapped to the nearest of the distinct command ``levels`` (within
    ``tol``) and attributed to the latest step using that level published before the
    sample's receipt. A sample reflecting step ``j`` also reflects every earlier step not
    yet seen (a step superseded before any sample showed it is measured to that sample).
    Samples must be in receipt order. Returns (indices, number of unmatched samples).
    """
    first = np.full(onset_ns.size, -1, dtype=np.int64)
    if onset_ns.size == 0 or recv_ns.size == 0:
        return first, 0
    level_of_onset = np.abs(onset_value[:, None] - levels[None, :]).argmin(axis=1)
    d = np.abs(out_value[:, None] - levels[None, :])
    level_of_out = d.argmin(axis=1)
    matched = d[np.arange(d.shape[0]), level_of_out] <= tol
    last_before = np.searchsorted(onset_ns, recv_ns, side="right") - 1
    seen = -1
    for i in np.flatnonzero(matched).tolist():
        k = int(last_before[i])
        m = level_of_out[i]
        while k > seen and level_of_onset[k] != m:
            k -= 1
        if k > seen:
            first[seen + 1 : k + 1] = i
            seen = k
    return first, int((~matched).sum())


# --------------------------------------------------------------------------------------


def _main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="benchmark helper processes")
    sub = ap.add_subparsers(dest="role", required=True)
    p = sub.add_parser("listen")
    p.add_argument("--topic", required=True)
    p.add_argument("--type", choices=("imu", "vector3"), default="imu")
    p.add_argument("--out", required=True)
    add_executor_arg(p)
    p = sub.add_parser("command")
    p.add_argument("--topic", default="spin_rate_cmd")
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--hold-ms", type=float, default=10.0)
    p.add_argument("--axis", choices=("x", "y", "z"), default="x")
    p.add_argument("--lo", type=float, default=-20.0, help="lowest command, rad/s")
    p.add_argument("--hi", type=float, default=20.0, help="highest command, rad/s")
    p.add_argument("--levels", type=int, default=41)
    p.add_argument("--out", required=True)
    add_executor_arg(p)
    p = sub.add_parser("feed")
    p.add_argument("--topic", default="modal_frequencies")
    p.add_argument("--rate", type=float, default=2000.0)
    p.add_argument("--levels", type=int, default=101)
    p.add_argument(
        "--axes", action="store_true", help="publish on <topic>/x, /y and /z, one stamp a tick"
    )
    p.add_argument("--out", required=True)
    add_executor_arg(p)
    p = sub.add_parser("truth")
    p.add_argument("--topic", default="truth/imu")
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--amplitude", type=float, default=20.0, help="peak body rate, rad/s")
    p.add_argument("--out", required=True)
    add_executor_arg(p)
    args = ap.parse_args(argv)
    roles: dict[str, Callable[[argparse.Namespace], None]] = {
        "listen": _role_listen,
        "command": _role_command,
        "feed": _role_feed,
        "truth": _role_truth,
    }
    roles[args.role](args)


if __name__ == "__main__":
    _main(sys.argv[1:])
