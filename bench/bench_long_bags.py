"""Benchmark: memory and time per message of long bags, against a short one in the same run.

Two bags of the mode-matched constant-rate gyro at 1 kHz are made with ``cberb simulate``:
a short baseline (default 10 minutes, 2.4 million messages) and a long one (default 3
hours, 43 million messages). Each is then processed by ``cberb simulate`` (its making),
``cberb replay`` and ``cberb allan``, each in its own process, and for each run the
benchmark records the peak resident memory (``ru_maxrss`` of the child, from ``wait4``),
the wall time and the time per message. Targets: peak memory under 1 GB for the long bag,
and a time per message of the long bag within 1.2 times the short one's. The bags go to
``--workdir`` (default: the system temp directory; the long one needs about 10 GB) and are
deleted afterwards.

    python bench/bench_long_bags.py [--short 600] [--long 10800] [--rate 1000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

GB = 1 << 30
TARGET_RSS_BYTES = GB
TARGET_RATIO = 1.2


def _cberb() -> list[str]:
    """The command line of ``cberb`` in this interpreter's environment."""
    return [sys.executable, "-m", "cberb_ros.cli"]


def run(argv: list[str]) -> dict[str, Any]:
    """Run one command; its peak resident memory (bytes), wall time and JSON output.

    The child is reaped with ``wait4``, whose rusage carries that child's own peak RSS.
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        text, errors = out.read().decode(), err.read().decode()
    if proc.returncode != 0:
        msg = f"{' '.join(argv)} failed ({proc.returncode}): {errors[-500:]}"
        raise RuntimeError(msg)
    return {
        "wall_s": wall,
        "max_rss_bytes": usage.ru_maxrss * 1024,  # Linux reports KiB
        "result": json.loads(text.strip().splitlines()[-1]),
    }


def measure(bag: Path, seconds: float, rate: float) -> dict[str, Any]:
    """simulate, replay and allan of one bag, each measured."""
    sim = run(
        [
            *_cberb(),
            "simulate",
            "--profile",
            "constant",
            "--amplitude",
            "1.0",
            "--duration",
            repr(seconds),
            "--rate",
            repr(rate),
            "--output",
            str(bag),
            "--quiet",
            "--json",
        ]
    )
    messages = int(sim["result"]["message_count"])
    size = sum(f.stat().st_size for f in bag.iterdir())
    replay = run([*_cberb(), "replay", str(bag), "--json"])
    allan = run([*_cberb(), "allan", str(bag), "--json"])
    out: dict[str, Any] = {"seconds": seconds, "messages": messages, "bytes": size}
    for name, r in (("simulate", sim), ("replay", replay), ("allan", allan)):
        out[name] = {
            "wall_s": r["wall_s"],
            "max_rss_bytes": r["max_rss_bytes"],
            "us_per_message": 1e6 * r["wall_s"] / messages,
        }
    out["replay"]["elapsed_s"] = replay["result"]["elapsed_s"]
    out["replay"]["us_per_message_inside"] = 1e6 * replay["result"]["elapsed_s"] / messages
    out["replay"]["arw_rad_s_per_sqrt_hz"] = replay["result"]["allan"]["arw_rad_s_per_sqrt_hz"]
    out["allan"]["arw_rad_s_per_sqrt_hz"] = allan["result"]["arw_rad_s_per_sqrt_hz"]
    out["allan"]["bias_instability_rad_s"] = allan["result"]["bias_instability_rad_s"]
    out["allan"]["grade"] = allan["result"]["grade"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=float, default=600.0, help="baseline bag, simulated s")
    ap.add_argument("--long", type=float, default=10_800.0, help="long bag, simulated s")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz")
    ap.add_argument("--workdir", default=None, help="where the bags go (deleted afterwards)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead")
    ap.add_argument("--out", metavar="FILE.json", help="also write the JSON result here")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench_long_bags_", dir=args.workdir))
    try:
        short = measure(work / "short", args.short, args.rate)
        shutil.rmtree(work / "short")
        long = measure(work / "long", args.long, args.rate)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    ratios = {
        name: long[name]["us_per_message"] / short[name]["us_per_message"]
        for name in ("simulate", "replay", "allan")
    }
    ratios["replay_inside"] = (
        long["replay"]["us_per_message_inside"] / short["replay"]["us_per_message_inside"]
    )
    peak = max(long[name]["max_rss_bytes"] for name in ("simulate", "replay", "allan"))
    out = {
        "rate_hz": args.rate,
        "short": short,
        "long": long,
        "time_per_message_ratio": ratios,
        "long_peak_rss_bytes": peak,
        "targets_met": bool(
            peak < TARGET_RSS_BYTES
            and all(ratios[k] <= TARGET_RATIO for k in ("simulate", "replay", "allan"))
        ),
    }
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'':<10} {'bag':<6} {'messages':>11} {'peak RSS':>10} {'wall':>9} {'us/msg':>8}")
    for label, bag in (("short", short), ("long", long)):
        for name in ("simulate", "replay", "allan"):
            r = bag[name]
            print(
                f"{name:<10} {label:<6} {bag['messages']:>11,} "
                f"{r['max_rss_bytes'] / 2**20:>8.0f} MiB {r['wall_s']:>8.1f}s "
                f"{r['us_per_message']:>8.3f}"
            )
    for name, ratio in ratios.items():
        print(f"time per message, long / short, {name}: {ratio:.3f} (target <= {TARGET_RATIO})")
    print(f"peak resident memory of the long bag: {peak / 2**20:.0f} MiB (target < 1024 MiB)")
    print("targets met" if out["targets_met"] else "TARGETS MISSED")


if __name__ == "__main__":
    main()
