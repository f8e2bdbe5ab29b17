"""Shared helpers for tests that run the console scripts and talk to them over DDS.

``Proc`` starts a console script (gyro_sim, rate_estimator, cberb) with its stderr read by
a thread, so progress lines can be waited for and long runs never block on a full pipe.
``Probe`` is a node in a private rclpy context on a chosen domain, with deadline-bound
waits and parameter-service calls. ``StampLog`` records header stamps and receipt times of
a sample stream compactly (a 10-minute run at 1 kHz is 600 000 samples) and sums up both
kinds of gap. test/conftest.py puts this directory on sys.path (pytest runs in importlib
mode, which leaves sys.path alone), so test modules ``import _rosutil``.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from array import array
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

# Discovery between processes takes 2-3 s and start-up (imports) 1-3 s; a loaded machine
# stretches both.
DEADLINE_S = 30.0
NS = 1_000_000_000
# gyro_sim back-fills a late tick up to this lag; beyond it the sample grid restarts (a gap).
CATCH_UP_HORIZON_S = 0.5
# `cberb record`'s progress line (stderr, every 0.5 s, after a flush).
RECORD_PROGRESS = re.compile(r"written=(\d+) flushed=(\d+) topics=(\d+)/(\d+)")


def base_domain() -> int:
    """This run's ROS domain: the Makefile's ROS_DOMAIN_ID, else one from the PID above 100."""
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(env) if env else 101 + os.getpid() % 100


def private_domain(offset: int) -> int:
    """A domain of its own (for processes on absolute topic names): base + offset, wrapped."""
    return (base_domain() + offset) % 230


def script(name: str) -> str:
    """Path of an installed console script (PATH first, then next to this interpreter)."""
    found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    assert found, f"console script {name} not installed"
    return found


def child_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * NS + int(msg.header.stamp.nanosec)


def ros_args(params: dict[str, Any], namespace: str | None = None) -> list[str]:
    """``--ros-args [-r __ns:=NS] -p name:=value ...`` (floats keep a decimal point)."""
    out = ["--ros-args"]
    if namespace:
        out += ["-r", f"__ns:={namespace}"]
    from cberb_ros.nodes._parameters import argument_text

    for k, v in params.items():
        out += ["-p", f"{k}:={argument_text(v)}"]
    return out


class Proc:
    """A child process; stderr lines (and stdout) are collected by threads."""

    def __init__(self, argv: list[str], domain: int, log: Path) -> None:
        self.argv = argv
        self.popen = subprocess.Popen(
            argv, env=child_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        self.started = time.monotonic()
        self.lines: list[str] = []
        self._out: list[bytes] = []
        self.log = log
        self._threads = [
            threading.Thread(target=self._collect, args=(self.popen.stderr,), daemon=True),
            threading.Thread(target=self._drain, args=(self.popen.stdout,), daemon=True),
        ]
        for t in self._threads:
            t.start()

    @classmethod
    def console(
        cls, name: str, args: Iterable[str], domain: int, log_dir: Path, tag: str | None = None
    ) -> Proc:
        return cls([script(name), *args], domain, log_dir / f"{tag or name}.log")

    def _collect(self, stream: IO[bytes]) -> None:
        for raw in stream:
            self.lines.append(raw.decode(errors="replace").rstrip("\n"))

    def _drain(self, stream: IO[bytes]) -> None:
        for raw in stream:
            self._out.append(raw)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, n: int = 5) -> list[str]:
        return self.lines[-n:]

    def progress(self) -> tuple[int, int, int] | None:
        """(written, flushed, topics) of the last `cberb record` progress line, if any."""
        for line in reversed(self.lines):
            m = RECORD_PROGRESS.search(line)
            if m:
                return int(m[1]), int(m[2]), int(m[3])
        return None

    def wait_for(self, pred: Callable[[], bool], what: str, timeout: float = DEADLINE_S) -> float:
        """Poll ``pred`` until true (seconds waited); fail if the process exits or time runs out."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if pred():
                return time.monotonic() - t0
            assert self.alive(), f"{self.argv[0]} exited early: {self.tail()}"
            time.sleep(0.05)
        raise AssertionError(f"{what} within {timeout} s; last lines: {self.tail()}")

    def kill9(self) -> int:
        """SIGKILL and reap; the return code (-9)."""
        os.kill(self.popen.pid, signal.SIGKILL)
        return self.popen.wait(timeout=DEADLINE_S)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> tuple[int, str]:
        """Signal, wait (SIGKILL after ``timeout``), write the log; (return code, stdout)."""
        if self.alive():
            self.popen.send_signal(sig)
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
        for t in self._threads:
            t.join(timeout=2.0)
        self.log.write_text("\n".join(self.lines))
        return self.popen.returncode, b"".join(self._out).decode(errors="replace")


def kill_recording_and_repair(rec: Proc, bag: Path) -> tuple[int, int, dict[str, Any]]:
    """SIGKILL a running `cberb record`, then `cberb bag-repair --json` its bag.

    Returns (written, flushed) from the last progress line before the kill and the repair's
    JSON report.
    """
    code = rec.kill9()
    assert code == -signal.SIGKILL, code
    rec.stop()  # joins the readers: every line printed before the kill is in ``rec.lines``
    written, flushed, _ = rec.progress() or (0, 0, 0)
    repair = subprocess.run(
        [script("cberb"), "bag-repair", str(bag), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert repair.returncode == 0, repair.stderr
    return written, flushed, json.loads(repair.stdout)


def replay_cli(bag: Path) -> dict[str, Any]:
    """`cberb replay BAG --json --no-allan`: must exit 0; its JSON."""
    run = subprocess.run(
        [script("cberb"), "replay", str(bag), "--json", "--no-allan"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    result: dict[str, Any] = json.loads(run.stdout)
    return result


class Probe:
    """A node in a private context on ``domain``, with one executor and deadline-bound waits.

    With ``namespace`` it is also the harness of in-process tests: the nodes under test join
    its executor (``add``) in that namespace with ``node_kwargs`` (which keeps /clock private
    to the namespace too), ``collect`` gathers a topic, ``keep_publishing`` repeats a message
    every 50 ms.
    """

    def __init__(self, domain: int, name: str = "probe", namespace: str | None = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.ns = namespace or ""
        self.nodes: list[Any] = []
        self.node = self.add(Node(name, namespace=namespace, context=self.context))
        self._repeat: list[tuple[Any, Any]] = []
        self.node.create_timer(0.05, self._republish)

    def add(self, node: Any) -> Any:
        """Spin ``node`` with the probe; it is destroyed at ``close``."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node_kwargs(self, params: dict[str, Any]) -> dict[str, Any]:
        """Keyword arguments of a node under test: this context and namespace, ``params``."""
        from rclpy.parameter import Parameter

        return {
            "context": self.context,
            "namespace": self.ns or None,
            "parameter_overrides": [Parameter(k, value=v) for k, v in params.items()],
            # The simulated clock stays private to this test.
            "cli_args": ["--ros-args", "-r", f"/clock:={self.ns}/clock"],
        }

    def collect(self, msg_type: Any, topic: str, qos: Any = None) -> list[Any]:
        """Every message of ``topic`` from now on (reliable, depth 1000 by default)."""
        if qos is None:
            from rclpy.qos import QoSProfile, ReliabilityPolicy

            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        out: list[Any] = []
        self.node.create_subscription(msg_type, topic, out.append, qos)
        return out

    def keep_publishing(self, pub: Any, msg: Any | None) -> None:
        """Publish ``msg`` on ``pub`` now and every 50 ms (None: stop)."""
        self._repeat = [] if msg is None else [(pub, msg)]
        self._republish()

    def _republish(self) -> None:
        for pub, msg in self._repeat:
            pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.context.try_shutdown()

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def spin_until(self, pred: Callable[[], bool], timeout: float = DEADLINE_S) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return pred()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def client(self, srv_type: Any, name: str, timeout: float = DEADLINE_S) -> Any:
        client = self.node.create_client(srv_type, name)
        assert self.spin_until(client.service_is_ready, timeout), f"{name} never appeared"
        return client

    def call(self, client: Any, request: Any, timeout: float = DEADLINE_S) -> Any:
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f"{client.srv_name} did not answer"
        return future.result()

    def call_once(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """One call of service ``name`` through a client made for it and destroyed after."""
        client = self.client(srv_type, name, timeout)
        try:
            return self.call(client, request, timeout)
        finally:
            self.node.destroy_client(client)

    def set_params(self, client: Any, params: dict[str, Any]) -> list[Any]:
        """Through a SetParameters client: one result per parameter, in order."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in params.items()]
        )
        return list(self.call(client, req).results)


def diag_values(status: Any) -> dict[str, str]:
    """A DiagnosticStatus's key-value pairs ({} for None)."""
    return {} if status is None else {kv.key: kv.value for kv in status.values}


def latest_status(msgs: Iterable[Any], prefix: str) -> Any:
    """The newest DiagnosticStatus named ``prefix...`` in a list of DiagnosticArray, or None."""
    for m in reversed(list(msgs)):
        for s in statuses(m, prefix):
            return s
    return None


def statuses(msg: Any, prefix: str) -> list[Any]:
    """The DiagnosticStatus entries of a DiagnosticArray whose name starts with ``prefix``."""
    return [s for s in msg.status if s.name.startswith(prefix)]


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class GapReport:
    """Both kinds of gap of a sample stream, for a period of ``period_ns``."""

    samples: int
    period_ns: int
    stamp_steps_off_grid: int  # consecutive stamps not exactly one period apart
    missing: int  # samples the stamp grid says should be there but are not
    duplicates_or_backwards: int
    max_stamp_gap_ns: int
    max_receive_gap_s: float
    p999_receive_gap_s: float
    receive_gaps_over_two_periods: int
    max_latency_s: float  # receipt wall time minus header stamp (same host, same clock)
    p999_latency_s: float

    def assert_continuous(self) -> None:
        """Stamps exactly one period apart throughout (none missing, none repeated): no gap at
        all, hence none over two periods. Receipt: no silence as long as the catch-up horizon.
        """
        assert self.missing == 0 and self.stamp_steps_off_grid == 0, self.text()
        assert self.duplicates_or_backwards == 0, self.text()
        assert self.max_stamp_gap_ns == self.period_ns, self.text()
        assert self.max_receive_gap_s < CATCH_UP_HORIZON_S, self.text()

    def text(self) -> str:
        return (
            f"{self.samples} samples; stamps: max gap {self.max_stamp_gap_ns / 1e6:.3f} ms, "
            f"{self.stamp_steps_off_grid} off-grid steps, {self.missing} missing, "
            f"{self.duplicates_or_backwards} duplicate/backwards; receive: max gap "
            f"{1e3 * self.max_receive_gap_s:.1f} ms, p99.9 {1e3 * self.p999_receive_gap_s:.2f} ms,"
            f" {self.receive_gaps_over_two_periods} gaps > 2 periods; latency: max "
            f"{1e3 * self.max_latency_s:.1f} ms, p99.9 {1e3 * self.p999_latency_s:.1f} ms"
        )


class StampLog:
    """Header stamps, receipt times (monotonic and wall) of a stream, in flat arrays."""

    def __init__(self) -> None:
        self.stamps = array("q")
        self.mono = array("q")
        self.wall = array("q")

    def add(self, msg: Any) -> None:
        self.mono.append(time.monotonic_ns())
        self.wall.append(time.time_ns())
        self.stamps.append(stamp_ns(msg))

    def __len__(self) -> int:
        return len(self.stamps)

    def report(self, period_ns: int, start: int = 0, stop: int | None = None) -> GapReport:
        s = np.frombuffer(self.stamps, dtype=np.int64)[start:stop]
        m = np.frombuffer(self.mono, dtype=np.int64)[start:stop]
        w = np.frombuffer(self.wall, dtype=np.int64)[start:stop]
        assert s.size >= 2, f"only {s.size} samples"
        ds = np.diff(s)
        dm = np.diff(m) / NS
        lat = (w - s) / NS
        return GapReport(
            samples=int(s.size),
            period_ns=period_ns,
            stamp_steps_off_grid=int(np.count_nonzero(ds != period_ns)),
            missing=int(np.sum(np.maximum(ds[ds > period_ns] // period_ns - 1, 0))),
            duplicates_or_backwards=int(np.count_nonzero(ds <= 0)),
            max_stamp_gap_ns=int(ds.max()),
            max_receive_gap_s=float(dm.max()),
            p999_receive_gap_s=float(np.quantile(dm, 0.999)),
            receive_gaps_over_two_periods=int(np.count_nonzero(dm > 2 * period_ns / NS)),
            max_latency_s=float(lat.max()),
            p999_latency_s=float(np.quantile(lat, 0.999)),
        )
