"""Benchmark: ``cberb simulate`` and ``cberb replay`` against plain rosbags loops, same run.

Baselines, measured in the same process on the same messages:

* write: ``rosbags.rosbag2.Writer`` (MCAP storage, rosbag2 v9) writing the simulated bag's
  messages, already serialised, one ``write`` call per message, in log-time order;
* read: ``rosbags.rosbag2.Reader.messages()`` iterated over the simulated bag without
  deserialising anything.

Ours: ``simulate_bag`` end to end (measurement model, bulk CDR encoding, 1 Hz diagnostics
through the typestore, chunked MCAP, metadata) and ``replay_bag`` end to end (bulk read,
decode, inversion, comparison, latency, Allan deviation; no plot). Targets: simulate
>= 200k msgs/s and >= 0.75 x the rosbags write; replay >= 300k msgs/s and >= 0.75 x the
rosbags read. Each figure is the best of ``--repeat`` runs.

    python bench/bench_simulate_replay.py [--duration 100] [--rate 1000] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from _timing import best_of  # bench/ is on sys.path when run as a script

from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor.profiles import RateProfile


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=100.0, help="simulated seconds")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print one JSON object instead")
    ap.add_argument("--out", metavar="FILE.json", help="also write the JSON result here")
    args = ap.parse_args()

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    from cberb_ros.bags.cdr import typestore

    store = typestore()
    config = GyroConfig(
        profile=RateProfile("sine", amplitude_rad_s=2.0, period_s=1.0),
        publish_rate=args.rate,
        seed=1,
    )
    work = Path(tempfile.mkdtemp(prefix="bench_simulate_replay_"))
    counter = iter(range(10**9))
    try:
        reference = work / "reference"
        result = simulate_bag(reference, config, duration_s=args.duration)
        n = result.message_count

        # The same messages, serialised, in log-time order, for the rosbags write loop.
        with Reader(reference) as reader:
            conns = {c.topic: c for c in reader.connections}
            rows = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        assert len(rows) == n

        def simulate() -> None:
            simulate_bag(work / f"sim{next(counter)}", config, duration_s=args.duration)

        def rosbags_write() -> None:
            with Writer(
                work / f"rw{next(counter)}", version=9, storage_plugin=StoragePlugin.MCAP
            ) as w:
                out = {
                    name: w.add_connection(name, c.msgtype, typestore=store)
                    for name, c in conns.items()
                }
                write = w.write
                for topic, t, data in rows:
                    write(out[topic], t, data)

        def replay() -> None:
            r = replay_bag(reference)
            assert r.metrics["offline_vs_online"]["/rate_estimate"]["identical"]

        def rosbags_read() -> None:
            count = 0
            with Reader(reference) as r:
                for _conn, _t, _data in r.messages():
                    count += 1
            assert count == n

        replay_read = replay_bag(reference).messages_read
        t = {
            "rosbags_write": best_of(rosbags_write, args.repeat),
            "simulate": best_of(simulate, args.repeat),
            "rosbags_read": best_of(rosbags_read, args.repeat),
            "replay": best_of(replay, args.repeat),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)

    rate = {
        "rosbags_write": n / t["rosbags_write"],
        "simulate": n / t["simulate"],
        "rosbags_read": n / t["rosbags_read"],
        "replay": replay_read / t["replay"],
    }
    out: dict[str, Any] = {
        "duration_s": args.duration,
        "sample_rate_hz": args.rate,
        "messages_in_bag": n,
        "messages_replayed": replay_read,
        "seconds": t,
        "rates_msgs_s": rate,
        "simulate_ratio": rate["simulate"] / rate["rosbags_write"],
        "replay_ratio": rate["replay"] / rate["rosbags_read"],
    }
    out["targets_met"] = bool(
        rate["simulate"] >= 200_000
        and out["simulate_ratio"] >= 0.75
        and rate["replay"] >= 300_000
        and out["replay_ratio"] >= 0.75
    )
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{n} messages ({args.duration:g} s at {args.rate:g} Hz, 4 topics + 1 Hz diagnostics)")
    print(f"{'path':<52} {'msgs/s':>12}")
    labels = {
        "rosbags_write": "(a) rosbags Writer.write, pre-serialised messages",
        "simulate": "(b) simulate_bag end to end",
        "rosbags_read": "(c) rosbags Reader.messages, no deserialisation",
        "replay": "(d) replay_bag end to end (no plot)",
    }
    for key, label in labels.items():
        print(f"{label:<52} {rate[key]:>12,.0f}")
    print(f"simulate ratio (b)/(a) {out['simulate_ratio']:.2f}  (target >= 0.75, b >= 200k)")
    print(f"replay ratio   (d)/(c) {out['replay_ratio']:.2f}  (target >= 0.75, d >= 300k)")
    print("targets met" if out["targets_met"] else "TARGETS MISSED")


if __name__ == "__main__":
    main()
