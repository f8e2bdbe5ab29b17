"""Benchmark: gyro_sim and rate_estimator against bare rclpy nodes measured in the same run.

Every node runs as its own process; a listener process (``_measure.py listen``) records
receipt times, a commander publishes ``spin_rate_cmd`` at 1 kHz with a value that steps
every 10 ms, a feeder publishes ``modal_frequencies`` at 2 kHz. This process only starts,
samples CPU (psutil, whole process, all threads, over the window) and analyses.

Cases, in this order (pairs adjacent in time, so drifting machine load hits both alike):
  executor survey   bare timer node at 1 kHz, each executor rclpy offers
  per publish rate  200 Hz, 1 kHz, 2 kHz, commands at 1 kHz in every case:
      bare          baselines.py timer (constant Imu)             } rate, CPU, jitter
      gyro_sim      default parameters (noise on)                 }
      bare-follow   baselines.py timer --follow                   } command-to-output
      gyro_sim      noise:=false (the ideal sensor: no tracker lag) } latency
      bare-follow-single   the same bare node on SingleThreadedExecutor (the nodes' fallback)
  estimator         feeder at 2 kHz into baselines.py republish, then into rate_estimator
  estimator-xyz     at 1 kHz: one topic into republish and the one-axis rate_estimator,
                    then modal_frequencies/x|y|z (three messages a sample) into
                    republish --axes and rate_estimator sensitive_axis:=xyz

The bare nodes use the executor the survey finds cheapest (``--executor`` to force one).
Targets: gyro_sim achieved rate >= 99.5 % of bare, CPU <= 1.5x bare, p99 jitter <= 1.5x
bare; command-to-output latency p99 <= one publish period + 0.5 ms.

    python bench/bench_nodes.py [--duration 10] [--quick] [--repeat N] [--json out.json]
    python bench/bench_nodes.py --tick-costs      # gyro_sim's hot path, us per call

Results and the profile of gyro_sim: docs/benchmarks_nodes.md.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import shlex
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import _measure as M
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PY = sys.executable
RATES_HZ = (200.0, 1000.0, 2000.0)
COMMAND_HZ = 1000.0
COMMAND_HOLD_MS = 10.0
FEED_HZ = 2000.0
FEED_XYZ_HZ = 1000.0  # samples a second, each three messages (one per axis) for xyz
TRUTH_HZ = 1000.0
CMD_LO, CMD_HI, CMD_LEVELS = -20.0, 20.0, 41
TARGET_RATE_RATIO = 0.995
TARGET_CPU_RATIO = 1.5
TARGET_JITTER_RATIO = 1.5
TARGET_LATENCY_EXTRA_MS = 0.5
TARGET_XYZ_CPU_RATIO = 1.3  # the three-axis unit against the one-axis gyro_sim


def _script(name: str) -> list[str]:
    """A console script of the venv this interpreter runs in, else ``python -m``."""
    path = os.path.join(os.path.dirname(PY), name)
    if os.path.exists(path):
        return [path]
    found = shutil.which(name)
    return [found] if found else [PY, "-m", f"cberb_ros.nodes.{name}"]


@dataclass
class Case:
    name: str
    argv: list[str]
    topic: str
    rate_hz: float
    command: bool = False
    feed: bool = False
    feed_axes: bool = False  # the feeder publishes modal_frequencies/x|y|z (one stamp a tick)
    truth: bool = False  # a truth/imu feeder at 1 kHz (input:=imu)
    levels: bool = False  # outputs carry the command in angular_velocity.x
    meta: dict[str, Any] = field(default_factory=dict)


def bare_timer(
    rate: float, executor: str, *, follow: bool = False, truth: bool = False
) -> list[str]:
    argv = [PY, os.path.join(HERE, "baselines.py"), "timer", "--rate", str(rate)]
    flags = (["--follow"] if follow else []) + (["--truth"] if truth else [])
    return [*argv, "--executor", executor, *flags]


NODE_CMD = {"gyro_sim": _script("gyro_sim"), "rate_estimator": _script("rate_estimator")}


def gyro_sim(rate: float, *params: str) -> list[str]:
    p = [f"publish_rate:={rate:.1f}", *params]
    return [*NODE_CMD["gyro_sim"], "--ros-args", *(a for x in p for a in ("-p", x))]


def _helper_role(case: Case) -> tuple[str, list[str]] | None:
    """The ``_measure.py`` role feeding the case (command, feed or truth) and its options."""
    if case.command:
        return "command", [
            "--rate",
            str(COMMAND_HZ),
            "--hold-ms",
            str(COMMAND_HOLD_MS),
            "--lo",
            str(CMD_LO),
            "--hi",
            str(CMD_HI),
            "--levels",
            str(CMD_LEVELS),
        ]
    if case.feed:
        return "feed", ["--rate", str(case.rate_hz), *(["--axes"] if case.feed_axes else [])]
    if case.truth:
        return "truth", ["--rate", str(TRUTH_HZ)]
    return None


def run_case(
    case: Case, children: M.Children, args: argparse.Namespace, domain: int, tmp: str
) -> dict[str, Any]:
    """Start the case's processes, measure one window, stop them all, analyse."""
    children.env["ROS_DOMAIN_ID"] = str(domain)
    tag = f"{case.name}-{domain}-{time.monotonic_ns()}"
    out: dict[str, Any] = {"case": case.name, "rate_hz": case.rate_hz, **case.meta}
    listen_npz = os.path.join(tmp, f"{tag}-listen.npz")
    helper_npz = os.path.join(tmp, f"{tag}-helper.npz")
    started: list[M.Child] = []
    try:
        node = children.start(f"{tag}-node", case.argv)
        started.append(node)
        listener = children.start(
            f"{tag}-listen",
            [
                PY,
                os.path.join(HERE, "_measure.py"),
                "listen",
                "--topic",
                case.topic,
                "--out",
                listen_npz,
            ],
            pipe_stdout=True,
        )
        started.append(listener)
        helper = None
        role = _helper_role(case)
        if role is not None:
            name, options = role
            helper = children.start(
                f"{tag}-{name}",
                [PY, os.path.join(HERE, "_measure.py"), name, *options, "--out", helper_npz],
            )
        if helper is not None:
            started.append(helper)
        # A survey case may never publish (a polling executor): give up sooner there.
        survey = case.meta.get("group") == "survey"
        deadline = min(args.discovery_timeout, 10.0) if survey else args.discovery_timeout
        if not M.wait_line(listener, "READY", deadline):
            if survey:
                # Evidence for the survey: what the silent node costs meanwhile.
                cpu, machine = M.cpu_window([node.pid], min(args.duration, 3.0))
                out.update(
                    cpu_percent=cpu[node.pid].percent,
                    machine_busy_percent=machine,
                    rate_hz=0.0,
                    n=0,
                    no_output=True,
                )
                return out
            raise RuntimeError(
                f"no message on {case.topic} within {deadline:g} s\n"
                + "\n".join(f"[{c.name}] {c.log_tail()}" for c in started)
            )
        time.sleep(args.warmup)
        pids = [c.pid for c in started]
        cpu, machine = M.cpu_window(pids, args.duration)
        win = cpu[node.pid]
        out["cpu_percent"] = win.percent
        out["listener_cpu_percent"] = cpu[listener.pid].percent
        if helper is not None:
            out["helper_cpu_percent"] = cpu[helper.pid].percent
        out["machine_busy_percent"] = machine
        out["load_avg_1min"] = os.getloadavg()[0]
    finally:
        # Helpers first (they write their records on SIGINT), the node last.
        codes = {c.name: children.stop(c, timeout_s=args.stop_timeout) for c in reversed(started)}
    if started:
        out["node_exit_code"] = codes.get(started[0].name)
    data = np.load(listen_npz)
    sel = M.window(data, win.start_ns, win.end_ns)
    recv = data["recv_ns"][sel]
    out.update(M.rate_and_jitter(recv, case.rate_hz, win.wall_s))
    if case.feed:
        fed = np.load(helper_npz)["pub_ns"]
        n_in = int(((fed >= win.start_ns) & (fed < win.end_ns)).sum())
        out["fed_rate_hz"] = n_in / win.wall_s
        lat = (recv - data["stamp_ns"][sel]) * 1e-9
        out["latency_p50_ms"], out["latency_p99_ms"] = (v * 1e3 for v in M.percentiles(lat))
        out["latency_max_ms"] = float(lat.max()) * 1e3 if lat.size else float("nan")
    if case.truth:
        fed = np.load(helper_npz)["pub_ns"]
        out["truth_rate_hz"] = int(((fed >= win.start_ns) & (fed < win.end_ns)).sum()) / (
            win.wall_s
        )
    if case.command:
        cmd = np.load(helper_npz)
        pub = cmd["pub_ns"]
        out["command_rate_hz"] = int(((pub >= win.start_ns) & (pub < win.end_ns)).sum()) / (
            win.wall_s
        )
        if case.levels:
            out.update(_latency(cmd, data, win))
    return out


def _latency(cmd: Any, data: Any, win: M.CpuWindow) -> dict[str, Any]:
    levels = np.array([M.command_value(k, CMD_LO, CMD_HI, CMD_LEVELS) for k in range(CMD_LEVELS)])
    tol = 0.25 * (CMD_HI - CMD_LO) / (CMD_LEVELS - 1)
    onset = cmd["onset_ns"]
    first, unmatched = M.first_reflecting(
        onset, cmd["onset_value"], levels, data["recv_ns"], data["x"], tol
    )
    # Steps published inside the window, leaving 100 ms for their output to arrive.
    inside = (onset >= win.start_ns) & (onset < win.end_ns - 100_000_000)
    hit = inside & (first >= 0)
    to_recv = (data["recv_ns"][first[hit]] - onset[hit]) * 1e-9
    to_stamp = (data["stamp_ns"][first[hit]] - onset[hit]) * 1e-9
    r50, r99 = M.percentiles(to_recv)
    s50, s99 = M.percentiles(to_stamp)
    return {
        "steps": int(inside.sum()),
        "steps_unreflected": int((inside & (first < 0)).sum()),
        "samples_unmatched": unmatched,
        "cmd_to_recv_p50_ms": r50 * 1e3,
        "cmd_to_recv_p99_ms": r99 * 1e3,
        "cmd_to_recv_p90_ms": M.percentiles(to_recv, (90.0,))[0] * 1e3,
        "cmd_to_recv_max_ms": float(to_recv.max()) * 1e3 if to_recv.size else float("nan"),
        "cmd_to_stamp_p50_ms": s50 * 1e3,
        "cmd_to_stamp_p99_ms": s99 * 1e3,
    }


def build_cases(args: argparse.Namespace, baseline_executor: str) -> list[Case]:
    cases: list[Case] = []
    for rate in RATES_HZ:
        r = f"{rate:g}"
        cases += [
            Case(
                f"bare@{r}",
                bare_timer(rate, baseline_executor),
                "imu/data_raw",
                rate,
                command=True,
                meta={"group": "rate", "executor": baseline_executor},
            ),
            Case(
                f"gyro_sim@{r}",
                gyro_sim(rate),
                "imu/data_raw",
                rate,
                command=True,
                meta={"group": "rate"},
            ),
            # The three-axis unit (sensitive_axis xyz) against the one-axis gyro_sim above.
            Case(
                f"gyro_sim-xyz@{r}",
                gyro_sim(rate, "sensitive_axis:=xyz"),
                "imu/data_raw",
                rate,
                command=True,
                meta={"group": "xyz"},
            ),
            Case(
                f"bare-follow@{r}",
                bare_timer(rate, baseline_executor, follow=True),
                "imu/data_raw",
                rate,
                command=True,
                levels=True,
                meta={"group": "latency", "executor": baseline_executor},
            ),
            Case(
                f"gyro_sim-ideal@{r}",
                gyro_sim(rate, "noise:=false"),
                "imu/data_raw",
                rate,
                command=True,
                levels=True,
                meta={"group": "latency"},
            ),
            # SingleThreadedExecutor (the nodes' fallback where rclpy has no EventsExecutor):
            # how much of a node's CPU the executor accounts for.
            Case(
                f"bare-follow-single@{r}",
                bare_timer(rate, "single", follow=True),
                "imu/data_raw",
                rate,
                command=True,
                levels=True,
                meta={"group": "latency", "executor": "single"},
            ),
        ]
    cases += [
        Case(
            "bare-republish@2000",
            [PY, os.path.join(HERE, "baselines.py"), "republish", "--executor", baseline_executor],
            "rate_estimate",
            FEED_HZ,
            feed=True,
            meta={"group": "estimator", "executor": baseline_executor},
        ),
        Case(
            "rate_estimator@2000",
            NODE_CMD["rate_estimator"],
            "rate_estimate",
            FEED_HZ,
            feed=True,
            meta={"group": "estimator"},
        ),
    ]
    # The three-axis estimator: three frequency callbacks per sample instead of one.
    republish = [PY, os.path.join(HERE, "baselines.py"), "republish"]
    xyz = ["--ros-args", "-p", "sensitive_axis:=xyz"]
    r = f"{FEED_XYZ_HZ:g}"
    cases += [
        Case(
            f"bare-republish@{r}",
            [*republish, "--executor", baseline_executor],
            "rate_estimate",
            FEED_XYZ_HZ,
            feed=True,
            meta={"group": "estimator-xyz", "executor": baseline_executor},
        ),
        Case(
            f"rate_estimator@{r}",
            NODE_CMD["rate_estimator"],
            "rate_estimate",
            FEED_XYZ_HZ,
            feed=True,
            meta={"group": "estimator-xyz"},
        ),
        Case(
            f"bare-republish-xyz@{r}",
            [*republish, "--axes", "--executor", baseline_executor],
            "rate_estimate",
            FEED_XYZ_HZ,
            feed=True,
            feed_axes=True,
            meta={"group": "estimator-xyz", "executor": baseline_executor},
        ),
        Case(
            f"rate_estimator-xyz@{r}",
            [*NODE_CMD["rate_estimator"], *xyz],
            "rate_estimate",
            FEED_XYZ_HZ,
            feed=True,
            feed_axes=True,
            meta={"group": "estimator-xyz"},
        ),
    ]
    return cases


def survey_cases() -> list[Case]:
    return [
        Case(
            f"executor:{ex}",
            bare_timer(1000.0, ex),
            "imu/data_raw",
            1000.0,
            meta={"group": "survey", "executor": ex},
        )
        for ex in M.EXECUTORS
    ]


def pick_executor(survey: Sequence[dict[str, Any]]) -> str:
    """Cheapest executor that kept >= 99 % of the rate and stopped on SIGINT."""
    ok = [
        r
        for r in survey
        if "error" not in r
        and r["rate_hz"] >= 0.99 * r["rate_hz_target"]
        and r.get("node_exit_code") == 0
    ]
    if not ok:
        ok = [r for r in survey if "error" not in r and r.get("node_exit_code") == 0]
    if not ok:
        return M.HELPER_EXECUTOR  # no survey run: the choice the recorded survey supports
    return str(min(ok, key=lambda r: r["cpu_percent"])["executor"])


# --------------------------------------------------------------------------------------
# Summary and table
# --------------------------------------------------------------------------------------


def _median(rows: list[dict[str, Any]], key: str) -> float:
    vals = [r[key] for r in rows if key in r and np.isfinite(r[key])]
    return float(statistics.median(vals)) if vals else float("nan")


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    by: dict[str, list[dict[str, Any]]] = {}
    for res in results:
        if "error" not in res:
            by.setdefault(res["case"], []).append(res)

    def med(case: str, key: str) -> float:
        return _median(by.get(case, []), key)

    s: dict[str, Any] = {"rates": {}}
    for rate in RATES_HZ:
        r = f"{rate:g}"
        b, g = f"bare@{r}", f"gyro_sim@{r}"
        row = {
            "bare_rate_hz": med(b, "rate_hz"),
            "gyro_rate_hz": med(g, "rate_hz"),
            "bare_cpu_percent": med(b, "cpu_percent"),
            "gyro_cpu_percent": med(g, "cpu_percent"),
            "bare_jitter_p99_ms": med(b, "jitter_p99_ms"),
            "gyro_jitter_p99_ms": med(g, "jitter_p99_ms"),
            "bare_jitter_p50_ms": med(b, "jitter_p50_ms"),
            "gyro_jitter_p50_ms": med(g, "jitter_p50_ms"),
            "bare_jitter_max_ms": med(b, "jitter_max_ms"),
            "gyro_jitter_max_ms": med(g, "jitter_max_ms"),
            "follow_lat_p50_ms": med(f"bare-follow@{r}", "cmd_to_recv_p50_ms"),
            "follow_lat_p99_ms": med(f"bare-follow@{r}", "cmd_to_recv_p99_ms"),
            "gyro_lat_p50_ms": med(f"gyro_sim-ideal@{r}", "cmd_to_recv_p50_ms"),
            "gyro_lat_p99_ms": med(f"gyro_sim-ideal@{r}", "cmd_to_recv_p99_ms"),
            "gyro_stamp_lat_p50_ms": med(f"gyro_sim-ideal@{r}", "cmd_to_stamp_p50_ms"),
            "gyro_stamp_lat_p99_ms": med(f"gyro_sim-ideal@{r}", "cmd_to_stamp_p99_ms"),
            "ideal_cpu_percent": med(f"gyro_sim-ideal@{r}", "cpu_percent"),
            "follow_cpu_percent": med(f"bare-follow@{r}", "cpu_percent"),
            "follow_single_cpu_percent": med(f"bare-follow-single@{r}", "cpu_percent"),
            "follow_single_lat_p50_ms": med(f"bare-follow-single@{r}", "cmd_to_recv_p50_ms"),
            "follow_single_lat_p99_ms": med(f"bare-follow-single@{r}", "cmd_to_recv_p99_ms"),
            "latency_target_ms": 1e3 / rate + TARGET_LATENCY_EXTRA_MS,
        }
        row["xyz_cpu_percent"] = med(f"gyro_sim-xyz@{r}", "cpu_percent")
        row["xyz_rate_hz"] = med(f"gyro_sim-xyz@{r}", "rate_hz")
        row["xyz_cpu_ratio"] = row["xyz_cpu_percent"] / row["gyro_cpu_percent"]
        row["pass_xyz"] = bool(row["xyz_cpu_ratio"] <= TARGET_XYZ_CPU_RATIO)
        row["rate_ratio"] = row["gyro_rate_hz"] / row["bare_rate_hz"]
        row["cpu_ratio"] = row["gyro_cpu_percent"] / row["bare_cpu_percent"]
        row["jitter_p99_ratio"] = row["gyro_jitter_p99_ms"] / row["bare_jitter_p99_ms"]
        row["pass_rate"] = bool(row["rate_ratio"] >= TARGET_RATE_RATIO)
        row["pass_cpu"] = bool(row["cpu_ratio"] <= TARGET_CPU_RATIO)
        row["pass_jitter"] = bool(row["jitter_p99_ratio"] <= TARGET_JITTER_RATIO)
        row["latency_p99_ratio"] = row["gyro_lat_p99_ms"] / row["follow_lat_p99_ms"]
        row["pass_latency"] = bool(row["gyro_lat_p99_ms"] <= row["latency_target_ms"])
        s["rates"][r] = row
    b, e = "bare-republish@2000", "rate_estimator@2000"
    est = {
        "bare_cpu_percent": med(b, "cpu_percent"),
        "est_cpu_percent": med(e, "cpu_percent"),
        "bare_rate_hz": med(b, "rate_hz"),
        "est_rate_hz": med(e, "rate_hz"),
        "fed_rate_hz": med(e, "fed_rate_hz"),
        "bare_lat_p50_ms": med(b, "latency_p50_ms"),
        "bare_lat_p99_ms": med(b, "latency_p99_ms"),
        "est_lat_p50_ms": med(e, "latency_p50_ms"),
        "est_lat_p99_ms": med(e, "latency_p99_ms"),
    }
    est["cpu_ratio"] = est["est_cpu_percent"] / est["bare_cpu_percent"]
    est["added_lat_p50_ms"] = est["est_lat_p50_ms"] - est["bare_lat_p50_ms"]
    est["added_lat_p99_ms"] = est["est_lat_p99_ms"] - est["bare_lat_p99_ms"]
    est["lat_p99_ratio"] = est["est_lat_p99_ms"] / est["bare_lat_p99_ms"]
    est["rate_ratio"] = est["est_rate_hz"] / est["bare_rate_hz"]
    est["pass_cpu"] = bool(est["cpu_ratio"] <= TARGET_CPU_RATIO)
    s["estimator"] = est
    r = f"{FEED_XYZ_HZ:g}"
    names = {
        "bare": f"bare-republish@{r}",
        "one": f"rate_estimator@{r}",
        "bare_xyz": f"bare-republish-xyz@{r}",
        "xyz": f"rate_estimator-xyz@{r}",
    }
    ex: dict[str, Any] = {"feed_hz": FEED_XYZ_HZ}
    for k, c in names.items():
        for key in ("cpu_percent", "rate_hz", "fed_rate_hz", "latency_p50_ms", "latency_p99_ms"):
            ex[f"{k}_{key}"] = med(c, key)
        # Per sample fed: a loaded machine makes the feeder fall short of its rate.
        ex[f"{k}_cpu_us_per_sample"] = _median(
            [
                {"us": r["cpu_percent"] * 1e4 / r["fed_rate_hz"]}
                for r in by.get(c, [])
                if r.get("fed_rate_hz", 0) > 0
            ],
            "us",
        )
    ex["xyz_vs_one_cpu_us_ratio"] = ex["xyz_cpu_us_per_sample"] / ex["one_cpu_us_per_sample"]
    ex["xyz_vs_one_cpu_ratio"] = ex["xyz_cpu_percent"] / ex["one_cpu_percent"]
    ex["xyz_vs_bare_cpu_ratio"] = ex["xyz_cpu_percent"] / ex["bare_cpu_percent"]
    ex["xyz_vs_bare_xyz_cpu_ratio"] = ex["xyz_cpu_percent"] / ex["bare_xyz_cpu_percent"]
    ex["one_vs_bare_cpu_ratio"] = ex["one_cpu_percent"] / ex["bare_cpu_percent"]
    s["estimator_xyz"] = ex
    s["survey"] = {
        k.split(":", 1)[1]: {
            "rate_hz": med(k, "rate_hz"),
            "cpu_percent": med(k, "cpu_percent"),
            "jitter_p99_ms": med(k, "jitter_p99_ms"),
            "stops_on_sigint": all(r.get("node_exit_code") == 0 for r in v),
            "no_output": any(r.get("no_output", False) for r in v),
        }
        for k, v in by.items()
        if k.startswith("executor:")
    }
    return s


def _ok(flag: bool) -> str:
    return "ok" if flag else "MISS"


def print_table(s: dict[str, Any], baseline_executor: str) -> None:
    print("\nExecutor survey: bare timer node publishing a constant Imu at 1 kHz")
    print(f"{'executor':18s} {'rate Hz':>9s} {'CPU %':>7s} {'p99 jit ms':>10s}  SIGINT")
    for ex, v in s["survey"].items():
        note = "  (no message at all)" if v["no_output"] else ""
        print(
            f"{ex:18s} {v['rate_hz']:9.1f} {v['cpu_percent']:7.1f} {v['jitter_p99_ms']:10.3f}"
            f"  {'stops' if v['stops_on_sigint'] else 'ignored (killed)'}{note}"
        )
    print(f"\ngyro_sim (noise on) vs bare timer ({baseline_executor}), commands at 1 kHz")
    print(
        f"{'rate':>6s} {'bare Hz':>9s} {'gyro Hz':>9s} {'ratio':>6s}  "
        f"{'bare %':>6s} {'gyro %':>6s} {'ratio':>6s}  "
        f"{'bare p99':>8s} {'gyro p99':>8s} {'ratio':>6s}  verdict (rate/cpu/jitter)"
    )
    for r, v in s["rates"].items():
        print(
            f"{r:>6s} {v['bare_rate_hz']:9.1f} {v['gyro_rate_hz']:9.1f} {v['rate_ratio']:6.3f}  "
            f"{v['bare_cpu_percent']:6.1f} {v['gyro_cpu_percent']:6.1f} {v['cpu_ratio']:6.2f}  "
            f"{v['bare_jitter_p99_ms']:8.3f} {v['gyro_jitter_p99_ms']:8.3f} "
            f"{v['jitter_p99_ratio']:6.2f}  "
            f"{_ok(v['pass_rate'])}/{_ok(v['pass_cpu'])}/{_ok(v['pass_jitter'])}"
        )
    print(
        "\nCPU %, commands at 1 kHz in all: bare timer | bare timer + command subscription "
        f"({baseline_executor}) | the same, SingleThreadedExecutor | gyro_sim noise on | off"
    )
    for r, v in s["rates"].items():
        print(
            f"{r:>6s} {v['bare_cpu_percent']:7.1f} {v['follow_cpu_percent']:7.1f} "
            f"{v['follow_single_cpu_percent']:7.1f} {v['gyro_cpu_percent']:7.1f} "
            f"{v['ideal_cpu_percent']:7.1f}"
        )
    print(
        "\nCommand-to-output latency, command publication to receipt of the first sample "
        "reflecting it (ms)"
    )
    print(
        f"{'rate':>6s} {'bare p50':>8s} {'bare p99':>8s} {'single p99':>10s} "
        f"{'gyro p50':>8s} {'gyro p99':>8s} "
        f"{'ratio':>6s} {'target':>7s}  {'stamp p50':>9s} {'stamp p99':>9s}  verdict"
    )
    for r, v in s["rates"].items():
        print(
            f"{r:>6s} {v['follow_lat_p50_ms']:8.3f} {v['follow_lat_p99_ms']:8.3f} "
            f"{v['follow_single_lat_p99_ms']:10.3f} "
            f"{v['gyro_lat_p50_ms']:8.3f} {v['gyro_lat_p99_ms']:8.3f} "
            f"{v['latency_p99_ratio']:6.2f} {v['latency_target_ms']:7.3f}  "
            f"{v['gyro_stamp_lat_p50_ms']:9.3f} {v['gyro_stamp_lat_p99_ms']:9.3f}  "
            f"{_ok(v['pass_latency'])}"
        )
    print(
        "\nThree-axis unit (sensitive_axis xyz) vs one-axis gyro_sim, CPU %, commands at 1 kHz "
        f"(target <= {TARGET_XYZ_CPU_RATIO:g}x)"
    )
    print(f"{'rate':>6s} {'one Hz':>8s} {'xyz Hz':>8s} {'one %':>7s} {'xyz %':>7s} {'ratio':>6s}")
    for r, v in s["rates"].items():
        print(
            f"{r:>6s} {v['gyro_rate_hz']:8.1f} {v['xyz_rate_hz']:8.1f} "
            f"{v['gyro_cpu_percent']:7.1f} {v['xyz_cpu_percent']:7.1f} "
            f"{v['xyz_cpu_ratio']:6.2f}  {_ok(v['pass_xyz'])}"
        )
    e = s["estimator"]
    print(
        f"\nrate_estimator vs bare republisher ({baseline_executor}), modal_frequencies at "
        f"2 kHz (fed {e['fed_rate_hz']:.0f} Hz)"
    )
    print(f"{'node':16s} {'out Hz':>8s} {'CPU %':>7s} {'stamp->recv p50':>15s} {'p99 ms':>8s}")
    print(
        f"{'bare republish':16s} {e['bare_rate_hz']:8.1f} {e['bare_cpu_percent']:7.1f} "
        f"{e['bare_lat_p50_ms']:15.3f} {e['bare_lat_p99_ms']:8.3f}"
    )
    print(
        f"{'rate_estimator':16s} {e['est_rate_hz']:8.1f} {e['est_cpu_percent']:7.1f} "
        f"{e['est_lat_p50_ms']:15.3f} {e['est_lat_p99_ms']:8.3f}"
    )
    print(
        f"ratios: CPU {e['cpu_ratio']:.2f} ({_ok(e['pass_cpu'])}), output rate "
        f"{e['rate_ratio']:.3f}, latency p99 {e['lat_p99_ratio']:.2f}; added latency "
        f"p50 {e['added_lat_p50_ms']:+.3f} ms, p99 {e['added_lat_p99_ms']:+.3f} ms"
    )

    x = s["estimator_xyz"]
    print(
        f"\nrate_estimator sensitive_axis xyz vs one axis vs bare republisher "
        f"({baseline_executor}), {x['feed_hz']:g} samples/s (xyz: three messages a sample)"
    )
    print(
        f"{'node':24s} {'in Hz':>7s} {'out Hz':>8s} {'CPU %':>7s} {'us/sample':>9s} "
        f"{'stamp->recv p50':>15s} {'p99 ms':>8s}"
    )
    rows = (
        ("bare republish", "bare"),
        ("rate_estimator (x)", "one"),
        ("bare republish --axes", "bare_xyz"),
        ("rate_estimator (xyz)", "xyz"),
    )
    for label, k in rows:
        print(
            f"{label:24s} {x[f'{k}_fed_rate_hz']:7.0f} {x[f'{k}_rate_hz']:8.1f} "
            f"{x[f'{k}_cpu_percent']:7.1f} {x[f'{k}_cpu_us_per_sample']:9.0f} "
            f"{x[f'{k}_latency_p50_ms']:15.3f} "
            f"{x[f'{k}_latency_p99_ms']:8.3f}"
        )
    print(
        f"CPU ratios: xyz / one axis {x['xyz_vs_one_cpu_ratio']:.2f} (per sample "
        f"{x['xyz_vs_one_cpu_us_ratio']:.2f}), xyz / bare "
        f"{x['xyz_vs_bare_cpu_ratio']:.2f}, xyz / bare --axes "
        f"{x['xyz_vs_bare_xyz_cpu_ratio']:.2f}, one axis / bare {x['one_vs_bare_cpu_ratio']:.2f}"
    )


# --------------------------------------------------------------------------------------
# Per-tick costs of gyro_sim's hot path, in process (no executor), for the profile notes
# --------------------------------------------------------------------------------------


def tick_costs(n: int = 20000) -> dict[str, float]:
    """Microseconds per call of each piece of ``GyroSimNode._publish_sample``."""
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu

    from cberb_ros.model import DeviceParameters
    from cberb_ros.model.inversion import (
        DEFAULT_SUM_TOLERANCE,
        invert_rate_scalar,
        invert_rate_unchecked,
    )
    from cberb_ros.nodes._common import SENSOR_QOS, ImuTemplate, imu_record, stamp_from_ns
    from cberb_ros.sensor.measurement import FmGyroSimulator
    from cberb_ros.sensor.noise import NoiseSettings
    from cberb_ros.sensor.operating import build_operating_point

    assert DEFAULT_SUM_TOLERANCE == 1e-3
    op = build_operating_point(
        DeviceParameters(), vdc_drive=10.0, vdc_sense=5.0, mode_match=True, quality_factor=1e4
    )
    sim = FmGyroSimulator(op, NoiseSettings(), sample_rate_hz=1000.0, seed=0)
    ideal = FmGyroSimulator(op, NoiseSettings(enabled=False), sample_rate_hz=1000.0)
    est = sim.estimator
    s = sim.step(3.0)
    lo, hi, wh = s.lower_hz, s.upper_hz, s.whirl
    rate_np = float(invert_rate_unchecked(op, np.array([lo]), np.array([hi]), wh)[0][0])
    rate_sc, _ = invert_rate_scalar(op, lo, hi, wh)
    rates = [3.0 + 1e-3 * (i % 7) for i in range(n)]

    def cold_call(fn: Any, reps: int = 1000) -> float:
        times = []
        for _ in range(reps):
            time.sleep(0.001)
            t0 = time.perf_counter_ns()
            fn()
            times.append(time.perf_counter_ns() - t0)
        return float(np.median(times)) / 1e3

    def per_call(fn: Any, reps: int = n) -> float:
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        return (time.perf_counter() - t0) / reps * 1e6

    out: dict[str, float] = {}
    # The physical error sources' own cost: the same tracker noise with and without them
    # (bias-reference noise makes the modes move every sample, so the pair is re-solved).
    bare = FmGyroSimulator(
        op,
        NoiseSettings(
            thermomechanical_noise=False,
            bias_noise_v_per_sqrt_hz=0.0,
            bias_flicker_v=0.0,
            bias_drift_v_per_sqrt_s=0.0,
        ),
        sample_rate_hz=1000.0,
        seed=0,
    )
    src_off = per_call(lambda: bare.step(3.0))
    src_on = per_call(lambda: sim.step(3.0))
    out["sim.step sources off (readout noise only), same rate"] = src_off
    out["sim.step every source on, same rate"] = src_on
    out["error sources' cost per sample (target <= 5 us)"] = src_on - src_off
    out["sim.step noise on, same rate"] = per_call(lambda: sim.step(3.0))
    it = iter(rates * 2)
    out["sim.step noise on, new rate each call"] = per_call(lambda: sim.step(next(it)), n // 4)
    out["sim.step noise off, same rate (cached)"] = per_call(lambda: ideal.step(3.0))
    # A per-sample acceleration (the truth's linear_acceleration): the cubic shifts and a
    # re-solved pair every sample.
    acc = (0.3, -0.2, 9.81)
    sim.step(3.0, acc)  # builds the operating point's acceleration model
    with_acc = per_call(lambda: sim.step(3.0, acc))
    out["sim.step every source on, same rate, per-sample acceleration"] = with_acc
    out["acceleration's own cost per sample (target <= 3 us)"] = with_acc - src_on
    from cberb_ros.sensor import settings as settings_
    from cberb_ros.sensor.three_axis import ThreeAxisGyro, axes_setup

    unit_values = {**settings_.defaults(), "sensitive_axis": "xyz"}
    unit = ThreeAxisGyro(axes_setup(unit_values), NoiseSettings(), sample_rate_hz=1000.0, seed=0)
    out["ThreeAxisGyro.step (xyz), same rate"] = per_call(lambda: unit.step(3.0, -1.0, 2.0))
    it3 = iter(rates * 2)
    out["ThreeAxisGyro.step (xyz), x at a new rate each call"] = per_call(
        lambda: unit.step(next(it3), -1.0, 2.0), n // 4
    )
    a_lo, a_hi = np.array([lo]), np.array([hi])
    out["RateEstimator.estimate (1 pair)"] = per_call(
        lambda: est.estimate(np.array([lo]), np.array([hi]), wh)
    )
    out["RateEstimator.variance_from_pair (1 pair; rate_estimator, per message)"] = per_call(
        lambda: est.variance_from_pair(lo, hi), n // 4
    )
    out["invert_rate_unchecked (1 pair)"] = per_call(
        lambda: invert_rate_unchecked(op, a_lo, a_hi, wh)
    )
    out["invert_rate_scalar (1 pair, math)"] = per_call(lambda: invert_rate_scalar(op, lo, hi, wh))
    out["scalar vs numpy |diff| rad/s"] = abs(rate_sc - rate_np)
    out["np.array([x]) x2 (wrapping the pair)"] = per_call(lambda: (np.array([lo]), np.array([hi])))
    out["stamp_from_ns (Time(sec=, nanosec=))"] = per_call(lambda: stamp_from_ns(1_700_000_000_123))
    t = Time()

    def set_time() -> None:
        t.sec = 1
        t.nanosec = 2

    out["reused Time, set sec/nanosec"] = per_call(set_time)
    imu = ImuTemplate("imu_link", "x")
    st = stamp_from_ns(1)
    out["ImuTemplate.fill"] = per_call(lambda: imu.fill(st, 1.0, 1e-6))
    f = Vector3Stamped()

    def fill_freq() -> None:
        f.header.stamp = st
        f.vector.x = lo
        f.vector.y = hi
        f.vector.z = 1.0

    out["modal_frequencies fill (4 setters)"] = per_call(fill_freq)
    rclpy.init()
    try:
        node = rclpy.create_node("tick_costs")
        pi = node.create_publisher(Imu, "tick_costs_imu", SENSOR_QOS)
        pf = node.create_publisher(Vector3Stamped, "tick_costs_freq", SENSOR_QOS)
        m = imu.fill(st, 1.0, 1e-6)
        out["publish Imu (no subscriber)"] = per_call(lambda: pi.publish(m))
        out["publish Vector3Stamped (no subscriber)"] = per_call(lambda: pf.publish(f))
        record = imu_record("imu_link", "x")
        out["fill and publish a serialised Imu record (no subscriber)"] = per_call(
            lambda: pi.publish(record.fill(1_700_000_000_123, 1.0, 1e-6))
        )
        clock = node.get_clock()
        out["get_clock().now().nanoseconds"] = per_call(lambda: clock.now().nanoseconds)
        out["time.time_ns()"] = per_call(time.time_ns)
        # The same pieces once per 1 ms, as the node runs them: after a sleep, code and data
        # are cold (medians of 1000 calls, each after time.sleep(0.001)).
        sub = node.create_subscription(Imu, "tick_costs_truth", lambda _m: None, 1, raw=True)

        def take() -> None:
            with sub.handle:
                sub.handle.take_message(sub.msg_type, True)

        it_cold = iter(3.0 + 1e-3 * i for i in range(10**6))
        cold_pieces: dict[str, Any] = {
            "sim.step noise on, new rate each call": lambda: sim.step(next(it_cold)),
            "get_clock().now().nanoseconds": lambda: clock.now().nanoseconds,
            "time.time_ns()": time.time_ns,
            "take_message of an empty subscription": take,
            "publish Imu (no subscriber)": lambda: pi.publish(m),
            "fill and publish a serialised Imu record (no subscriber)": lambda: pi.publish(
                record.fill(1_700_000_000_123, 1.0, 1e-6)
            ),
        }
        for name, fn in cold_pieces.items():
            out[f"{name}, after a 1 ms sleep (median)"] = cold_call(fn)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return out


# --------------------------------------------------------------------------------------


def _source_hashes() -> dict[str, str]:
    """Which version of the nodes was measured (they change while the bench is developed)."""
    import hashlib

    import cberb_ros

    root = os.path.dirname(cberb_ros.__file__)
    out = {}
    for rel in (
        "nodes/gyro_sim.py",
        "nodes/rate_estimator.py",
        "nodes/_gyro_sim_node.py",
        "nodes/_rate_estimator_node.py",
        "nodes/_common.py",
        "sensor/measurement.py",
        "sensor/estimation.py",
    ):
        with contextlib.suppress(OSError), open(os.path.join(root, rel), "rb") as f:
            out[rel] = hashlib.sha256(f.read()).hexdigest()[:12]
    return out


def bench_env() -> dict[str, str]:
    """The children's environment: this host only, Fast DDS unless chosen, unbuffered."""
    env = dict(os.environ)
    env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION=env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        PYTHONUNBUFFERED="1",
    )
    return env


def run_logged(
    case: Case,
    children: M.Children,
    args: argparse.Namespace,
    domain: int,
    tmp: str,
    t_start: float,
) -> dict[str, Any]:
    """:func:`run_case` with a progress line on stderr; a failure is a result with ``error``."""
    print(
        f"[{time.time() - t_start:6.1f} s] {case.name} (domain {domain}) ...",
        end="",
        flush=True,
        file=sys.stderr,
    )
    try:
        r = run_case(case, children, args, domain, tmp)
        r["rate_hz_target"] = case.rate_hz
        print(f" {r['rate_hz']:.1f} Hz, CPU {r['cpu_percent']:.1f} %", file=sys.stderr)
    except Exception as exc:
        r = {"case": case.name, "rate_hz_target": case.rate_hz, "error": str(exc), **case.meta}
        print(f" FAILED: {exc}", file=sys.stderr)
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="window per case, s")
    ap.add_argument("--quick", action="store_true", help="2 s per case (smoke test)")
    ap.add_argument("--json", metavar="FILE", help="write all results to FILE")
    ap.add_argument("--repeat", type=int, default=1, help="repeat the node cases; medians")
    ap.add_argument("--warmup", type=float, default=1.0, help="after the first message, s")
    ap.add_argument("--discovery-timeout", type=float, default=20.0)
    ap.add_argument("--stop-timeout", type=float, default=5.0)
    ap.add_argument("--domains", default="90-99", help="ROS_DOMAIN_ID range, rotated per case")
    ap.add_argument(
        "--executor",
        choices=("auto", *M.EXECUTORS),
        default="auto",
        help="baseline executor (auto: cheapest in the survey)",
    )
    ap.add_argument("--no-survey", action="store_true")
    ap.add_argument(
        "--only", default="", help="comma list of case names, or prefixes such as gyro_sim@"
    )
    ap.add_argument("--gyro-sim", help="command line run instead of the gyro_sim script")
    ap.add_argument("--rate-estimator", help="command line instead of rate_estimator")
    ap.add_argument(
        "--tick-costs",
        action="store_true",
        help="only time gyro_sim's hot-path pieces in process (microseconds)",
    )
    args = ap.parse_args(argv)
    if args.tick_costs:
        for k, v in tick_costs().items():
            print(f"{v:10.3g}  {k}")
        return 0
    if args.gyro_sim:
        NODE_CMD["gyro_sim"] = shlex.split(args.gyro_sim)
    if args.rate_estimator:
        NODE_CMD["rate_estimator"] = shlex.split(args.rate_estimator)
    if args.quick:
        args.duration = 2.0
        args.warmup = 0.5
    lo, hi = (int(x) for x in args.domains.split("-"))
    domains = list(range(lo, hi + 1))

    env = bench_env()
    tmp = tempfile.mkdtemp(prefix="bench_nodes_")
    children = M.Children(env=env, log_dir=tmp)
    results: list[dict[str, Any]] = []
    n = [0]
    t_start = time.time()

    def run(case: Case) -> dict[str, Any]:
        domain = domains[n[0] % len(domains)]
        n[0] += 1
        r = run_logged(case, children, args, domain, tmp, t_start)
        results.append(r)
        return r

    only = [p for p in args.only.split(",") if p]

    def wanted(c: Case) -> bool:
        # A full case name matches exactly ("bare@200" is not "bare@2000"); anything else
        # ("gyro_sim@", "executor:") is a prefix.
        return not only or any(
            c.name == p or (not p[-1].isdigit() and c.name.startswith(p)) for p in only
        )

    with M.terminate_on_signal(children):
        survey = [
            run(c)
            for _ in range(0 if args.no_survey else args.repeat)
            for c in survey_cases()
            if wanted(c)
        ]
        baseline = args.executor if args.executor != "auto" else pick_executor(survey)
        print(f"baseline executor: {baseline}", file=sys.stderr)
        for _ in range(args.repeat):
            for c in build_cases(args, baseline):
                if wanted(c):
                    run(c)
    summary = summarise(results)
    print_table(summary, baseline)
    errors = [r for r in results if "error" in r]
    for r in errors:
        print(f"\nFAILED {r['case']}: {r['error']}", file=sys.stderr)
    if args.json:
        doc = {
            "argv": sys.argv,
            "duration_s": args.duration,
            "baseline_executor": baseline,
            "machine": {
                "cpus": os.cpu_count(),
                "platform": platform.platform(),
                "python": platform.python_version(),
                "note": "shared machine; other jobs may have been running",
            },
            "node_sources_sha256": _source_hashes(),
            "results": results,
            "summary": summary,
        }
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=1, default=float)
    if errors:
        print(f"logs kept in {tmp}", file=sys.stderr)
        return 1
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
