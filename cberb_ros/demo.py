"""``cberb demo``: the main job on its embedded default (what ``make demo`` runs).

1. The reproduction table against the paper and the paper's figures.
2. The live gyroscope: gyro_sim and rate_estimator in one process (one executor), driven by
   a commander node publishing a sine on ``spin_rate_cmd``, recorded by ``cberb record`` (a
   second process) into an MCAP bag; then the bag is replayed offline and commanded,
   simulated and estimated rates are compared.
3. The robot-stack consumer (``cberb ahrs``, short form): a truth node's trajectory feeds the
   three-axis gyro_sim and a gz-sensors Gaussian IMU of the same white noise; the Fusion
   AHRS consumes each and its heading and tilt errors are set side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .argtypes import output_directory
from .figures import reproduction_table, write_figures
from .model import CberbError, DeviceParameters

DEMO_AMPLITUDE_RAD_S = 2.0
DEMO_PERIOD_S = 2.0
DEMO_PUBLISH_RATE_HZ = 200.0
DEMO_COMMAND_RATE_HZ = 200.0
DEMO_AHRS_DURATION_S = 6.0
# Discovery between the processes takes seconds on a loaded machine, more than a short
# --duration: the recording waits this long for its first message.
_FIRST_MESSAGE_WAIT_S = 60.0


class DemoError(CberbError, RuntimeError):
    """The live part of the demo could not run (no ROS, no messages)."""


def _print_table(rows: list[dict[str, str]]) -> None:
    keys = list(rows[0])
    widths = [max(len(k), *(len(str(r[k])) for r in rows)) for k in keys]
    print("  ".join(k.ljust(w) for k, w in zip(keys, widths, strict=True)))
    for r in rows:
        print("  ".join(str(r[k]).ljust(w) for k, w in zip(keys, widths, strict=True)))


def _record_in_child(bag: Path, duration_s: float, quiet: bool) -> dict[str, Any]:
    """``cberb record`` of the demo's topics, in its own process; its summary.

    A recorder in the nodes' own process shares their interpreter lock: under load the nodes'
    thread holds it while their reliable publishers wait on the slow reader, and the
    recording lost whole stretches of every topic.
    """
    cmd = [sys.executable, "-m", "cberb_ros.cli", "record", str(bag)]
    cmd += ["--duration", repr(float(duration_s)), "--wait", repr(_FIRST_MESSAGE_WAIT_S)]
    cmd += ["--json", *(["--quiet"] if quiet else [])]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=duration_s + 120.0)
    if not quiet and proc.stderr:
        sys.stderr.write(proc.stderr)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise DemoError(f"cberb record exited {proc.returncode}: {last}")
    summary: dict[str, Any] = json.loads(proc.stdout)
    return summary


def _live(out: Path, duration_s: float, quiet: bool) -> dict[str, Any]:
    """Run the nodes, record them with ``cberb record``, replay the bag; the comparison."""
    try:
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        from .nodes._gyro_sim_node import GyroSimNode
        from .nodes._rate_estimator_node import RateEstimatorNode
    except ImportError as exc:
        raise DemoError(f"the live demo needs rclpy ({exc}); run `make setup` first") from None
    from .bags.replay import plot_replay, replay_bag

    bag = out / "demo_bag"
    if bag.exists():
        shutil.rmtree(bag)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    params = [
        Parameter("mode_match", value=True),
        Parameter("vdc_sense", value=5.0),
        Parameter("noise", value=True),
        Parameter("publish_rate", value=DEMO_PUBLISH_RATE_HZ),
        Parameter("seed", value=7),
    ]
    sim = GyroSimNode(context=context, parameter_overrides=params)
    est = RateEstimatorNode(context=context)
    commander = rclpy.create_node("cberb_demo_commander", context=context)
    pub = commander.create_publisher(Vector3Stamped, "spin_rate_cmd", 10)
    t0 = time.monotonic()

    def command() -> None:
        msg = Vector3Stamped()
        msg.header.stamp = commander.get_clock().now().to_msg()
        msg.header.frame_id = "imu_link"
        t = time.monotonic() - t0
        msg.vector.x = DEMO_AMPLITUDE_RAD_S * math.sin(2 * math.pi * t / DEMO_PERIOD_S)
        pub.publish(msg)

    commander.create_timer(1.0 / DEMO_COMMAND_RATE_HZ, command)
    executor = SingleThreadedExecutor(context=context)
    for node in (sim, est, commander):
        executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while context.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, name="demo-nodes", daemon=True)
    spinner.start()
    try:
        summary = _record_in_child(bag, duration_s, quiet)
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        for node in (sim, est, commander):
            executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    if summary.get("message_count", 0) == 0:
        raise DemoError("no gyro messages were recorded within the demo's deadline")
    result = replay_bag(bag)
    plot = plot_replay(result, out / "demo_replay.png")
    report = result.as_dict()
    report["plot"] = str(plot)
    report["recorded"] = summary
    report["table"] = _comparison_rows(result)
    return report


def _cell(value: float) -> str:
    """A rate for the table; ``-`` where there is none yet (no command before its first)."""
    return f"{value:+.4f}" if math.isfinite(value) else "-"


def _comparison_rows(result: Any) -> list[dict[str, str]]:
    """A few samples: commanded, simulator's own estimate, rate_estimator, offline inversion."""
    rows: list[dict[str, str]] = []
    off = result.offline
    if off.stamp_ns.size == 0:
        return rows
    online = result.online
    sim = online.get("/imu/data_raw")
    est = online.get("/rate_estimate")
    for i in np.linspace(0, off.stamp_ns.size - 1, 9).astype(int):
        stamp = int(off.stamp_ns[i])
        row = {"t_s": f"{(stamp - off.stamp_ns[0]) / 1e9:.3f}"}
        cmd = result.command[i] if result.command is not None else float("nan")
        row["commanded_rad_s"] = _cell(cmd)
        for label, series in (("gyro_sim_imu_rad_s", sim), ("rate_estimate_rad_s", est)):
            value = "-"
            if series is not None:
                j = np.searchsorted(series.stamp_ns, stamp)
                if j < series.stamp_ns.size and series.stamp_ns[j] == stamp:
                    value = _cell(series.rate_rad_s[j])
            row[label] = value
        row["offline_rad_s"] = _cell(off.rate_rad_s[i])
        rows.append(row)
    return rows


def run_demo(args: argparse.Namespace) -> dict[str, Any]:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    device = DeviceParameters()
    rows = reproduction_table(device)
    files = write_figures(out / "figures", device, progress=not args.json)
    result: dict[str, Any] = {"reproduction": rows, "figures": [str(f) for f in files]}
    if not args.json:
        print("Reproduction of the paper (cberb reproduce):")
        _print_table(rows)
        print(f"\nFigures 2-7 written to {out / 'figures'}\n")
    if args.no_live:
        return result if args.json else {}
    live = _live(out, args.duration, quiet=args.json)
    result["live"] = {
        k: live[k]
        for k in ("bag", "plot", "errors", "offline_vs_online", "latency", "samples", "table")
        if k in live
    }
    comparison = _consumer(args.ahrs_duration)
    from .ahrs_plot import plot_comparison

    ahrs = comparison.as_dict()
    ahrs["plot"] = str(plot_comparison(comparison, out / "demo_ahrs.png"))
    result["ahrs"] = ahrs
    if args.json:
        return result
    print(
        f"Live run: gyro_sim + rate_estimator, sine {DEMO_AMPLITUDE_RAD_S} rad/s, "
        f"period {DEMO_PERIOD_S} s, mode-matched, noise on; recorded to {live['bag']}"
    )
    if live["table"]:
        _print_table(live["table"])
    print()
    for which, stats in live.get("errors", {}).items():
        if stats:
            print(
                f"{which:8s} vs commanded: rms {stats['rms_rad_s']:.4g} rad/s, bias "
                f"{stats['bias_rad_s']:.3g} rad/s, max {stats['max_abs_error_rad_s']:.3g} "
                f"rad/s, scale-factor error {stats['scale_factor_error']:.3g}"
            )
    for topic, agree in live.get("offline_vs_online", {}).items():
        print(f"offline inversion vs {topic}: identical={agree['identical']}")
    print(f"plot: {live['plot']}")
    from .ahrs_cli import print_comparison

    print(
        f"\nRobot-stack consumer (cberb ahrs --duration-s {args.ahrs_duration:g}): the Fusion "
        "AHRS fed by each gyro and the truth's accelerometer; errors against the truth"
    )
    print_comparison(comparison)
    print(f"plot: {ahrs['plot']}")
    return {}


def _consumer(duration_s: float) -> Any:
    """The robot-stack chains, live, for a short trajectory (`cberb ahrs`'s short form)."""
    try:
        from .nodes.robot_chain import ChainOptions, run_chains
    except ImportError as exc:
        raise DemoError(f"the live demo needs rclpy ({exc}); run `make setup` first") from None
    return run_chains(ChainOptions(duration_s=duration_s))


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and 0.5 <= value <= 3600):
        raise argparse.ArgumentTypeError(f"{text!r} s; allowed: 0.5 to 3600 s")
    return value


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add the ``demo`` subcommand to the ``cberb`` parser."""
    p = sub.add_parser("demo", parents=[common], help="reproduction table, figures, live nodes")
    p.add_argument(
        "--out",
        type=output_directory,
        default="demo_output",
        metavar="DIR",
        help="output directory (created if absent; demo_output)",
    )
    p.add_argument(
        "--duration", type=_duration, default=6.0, metavar="S", help="seconds of live recording"
    )
    p.add_argument(
        "--ahrs-duration",
        type=_duration,
        default=DEMO_AHRS_DURATION_S,
        metavar="S",
        help="seconds of the robot-stack consumer's trajectory",
    )
    p.add_argument("--no-live", action="store_true", help="skip the live ROS parts")
    p.set_defaults(handler=run_demo)
