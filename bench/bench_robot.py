"""Benchmark: gyro_sim inside a robot stack, a rate that changes every sample, at 1 kHz.

Targets of the robot-stack issue, each against a node measured in the same run, pairs
adjacent in time (drifting load hits both alike), medians over ``--repeat``:

  sine    gyro_sim ``profile:=sine`` (a new rate every sample) vs the bare timer node
          publishing a constant Imu: CPU <= 1.5x.
  imu     gyro_sim ``input:=imu`` fed ``truth/imu`` at 1 kHz (a new rate and acceleration
          every sample) vs the same bare node with the same feeder running: CPU <= 1.5x.
  xyz     the three-axis gyro_sim (``sensitive_axis:=xyz``, ``profile:=sine``) vs the
          one-axis one: CPU <= 1.3x (run where ``sensitive_axis`` takes ``xyz``).

And, without a target, what following a 1 kHz truth costs any Python node:

  follow  the bare timer that also subscribes ``truth/imu`` (a callback per message) vs the
          bare timer, both with the feeder running.
  imu/follow  gyro_sim ``input:=imu`` vs that bare follower.

The cases run as bench_nodes.py runs its own (one process a node, a listener, psutil CPU
over the window). The per-sample cost at a new rate is ``bench_nodes.py --tick-costs``.

    python bench/bench_robot.py [--duration 10] [--repeat 3] [--quick] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from typing import Any

import _measure as M
from bench_nodes import Case, _median, bare_timer, bench_env, gyro_sim, run_logged

RATE_HZ = 1000.0
TARGET_CPU_RATIO = 1.5
TARGET_XYZ_RATIO = 1.3


def has_xyz() -> bool:
    """True where gyro_sim's ``sensitive_axis`` takes ``xyz`` (the three-axis gyro)."""
    from cberb_ros.sensor.settings import setting

    return "xyz" in (setting("sensitive_axis").choices or ())


def build_cases(executor: str) -> list[Case]:
    r = f"{RATE_HZ:g}"
    cases = [
        Case(f"bare@{r}", bare_timer(RATE_HZ, executor), "imu/data_raw", RATE_HZ),
        Case(f"gyro_sim-sine@{r}", gyro_sim(RATE_HZ, "profile:=sine"), "imu/data_raw", RATE_HZ),
        Case(f"bare-truth@{r}", bare_timer(RATE_HZ, executor), "imu/data_raw", RATE_HZ, truth=True),
        Case(
            f"bare-follow-truth@{r}",
            bare_timer(RATE_HZ, executor, truth=True),
            "imu/data_raw",
            RATE_HZ,
            truth=True,
        ),
        Case(
            f"gyro_sim-imu@{r}",
            gyro_sim(RATE_HZ, "input:=imu"),
            "imu/data_raw",
            RATE_HZ,
            truth=True,
        ),
    ]
    if has_xyz():
        cases.append(
            Case(
                f"gyro_sim-xyz-sine@{r}",
                gyro_sim(RATE_HZ, "profile:=sine", "sensitive_axis:=xyz"),
                "imu/data_raw",
                RATE_HZ,
            )
        )
    return cases


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    by: dict[str, list[dict[str, Any]]] = {}
    for res in results:
        if "error" not in res:
            by.setdefault(res["case"], []).append(res)
    r = f"{RATE_HZ:g}"

    def cpu(name: str) -> float:
        return _median(by.get(f"{name}@{r}", []), "cpu_percent")

    def rate(name: str) -> float:
        return _median(by.get(f"{name}@{r}", []), "rate_hz")

    out: dict[str, Any] = {}
    pairs: dict[str, tuple[str, str, float | None]] = {
        "sine": ("gyro_sim-sine", "bare", TARGET_CPU_RATIO),
        "imu": ("gyro_sim-imu", "bare-truth", TARGET_CPU_RATIO),
        "xyz": ("gyro_sim-xyz-sine", "gyro_sim-sine", TARGET_XYZ_RATIO),
        "follow": ("bare-follow-truth", "bare-truth", None),
        "imu/follow": ("gyro_sim-imu", "bare-follow-truth", None),
    }
    for key, (node, base, target) in pairs.items():
        if f"{node}@{r}" not in by or f"{base}@{r}" not in by:
            continue
        ratio = cpu(node) / cpu(base)
        # The same ratio within each round (the two cases a minute apart at most): the load
        # drifts between rounds, so these show the scatter the medians smooth.
        rounds = {r["round"]: r["cpu_percent"] for r in by[f"{base}@{r}"] if "round" in r}
        per_round = [
            round(n["cpu_percent"] / rounds[n["round"]], 3)
            for n in by[f"{node}@{r}"]
            if n.get("round") in rounds
        ]
        out[key] = {
            "node": node,
            "baseline": base,
            "node_cpu_percent": cpu(node),
            "baseline_cpu_percent": cpu(base),
            "node_rate_hz": rate(node),
            "baseline_rate_hz": rate(base),
            "cpu_ratio": ratio,
            "cpu_ratio_per_round": per_round,
            "target": target,
            "pass": None if target is None else bool(ratio <= target),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="window per case, s")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of all cases; medians")
    ap.add_argument("--quick", action="store_true", help="2 s per case, one round")
    ap.add_argument("--warmup", type=float, default=1.0, help="after the first message, s")
    ap.add_argument("--discovery-timeout", type=float, default=20.0)
    ap.add_argument("--stop-timeout", type=float, default=5.0)
    ap.add_argument("--domains", default="80-89", help="ROS_DOMAIN_ID range, rotated per case")
    ap.add_argument("--executor", choices=M.EXECUTORS, default="events-future-1s")
    ap.add_argument("--json", metavar="FILE", help="write all results to FILE")
    args = ap.parse_args(argv)
    if args.quick:
        args.duration, args.warmup, args.repeat = 2.0, 0.5, 1
    lo, hi = (int(x) for x in args.domains.split("-"))
    domains = list(range(lo, hi + 1))
    tmp = tempfile.mkdtemp(prefix="bench_robot_")
    children = M.Children(env=bench_env(), log_dir=tmp)
    results: list[dict[str, Any]] = []
    t_start = time.time()
    with M.terminate_on_signal(children):
        for round_ in range(args.repeat):
            for i, case in enumerate(build_cases(args.executor)):
                domain = domains[(round_ * 10 + i) % len(domains)]
                res = run_logged(case, children, args, domain, tmp, t_start)
                res["round"] = round_
                results.append(res)
    summary = summarise(results)
    print(f"\ngyro_sim at {RATE_HZ:g} Hz, a new rate every sample (CPU % of one core, medians)")
    print(
        f"{'case':10s} {'node':>18s} {'baseline':>17s} {'node %':>7s} {'base %':>7s} "
        f"{'ratio':>6s} {'target':>6s}  verdict"
    )
    for key, v in summary.items():
        target = "-" if v["target"] is None else f"{v['target']:.2f}"
        verdict = {None: "-", True: "ok", False: "MISS"}[v["pass"]]
        rounds = " ".join(f"{x:.2f}" for x in v["cpu_ratio_per_round"])
        print(
            f"{key:10s} {v['node']:>18s} {v['baseline']:>17s} {v['node_cpu_percent']:7.1f} "
            f"{v['baseline_cpu_percent']:7.1f} {v['cpu_ratio']:6.2f} {target:>6s}  {verdict:5s}"
            f"  rounds: {rounds}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"argv": sys.argv, "results": results, "summary": summary}, f, indent=1)
    errors = [r for r in results if "error" in r]
    for r in errors:
        print(f"FAILED {r['case']}: {r['error']}", file=sys.stderr)
    if errors:
        print(f"logs kept in {tmp}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
