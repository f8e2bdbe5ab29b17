"""Benchmark: what each reading path costs, for the same messages written by each tool.

One simulated gyro bag (constant rate, 1 kHz, 60 s by default: 240 060 messages) is
written again as other tools write it: ``rosbags`` with MCAP storage (uncompressed chunks,
no CRC) and with sqlite3 storage, and ``mcap``'s writer with zstd and with lz4 chunks of
rosbag2's default size (768 KiB). For each bag, in the same run: the ``rosbags`` baseline
(``Reader.messages()`` iterated without deserialising), ``BagReader.iter_batches`` over
every topic (this package's chunk reader for MCAP, ``rosbags`` underneath for sqlite3),
and ``replay_bag`` end to end. Each figure is the best of ``--repeat`` runs.

    python bench/bench_bag_paths.py [--duration 60] [--rate 1000] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from _timing import best_of  # bench/ is on sys.path when run as a script

from cberb_ros.bags import BagReader
from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.metadata import RELIABLE_QOS, BagMetadata, TopicRecord, dump_qos
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor.profiles import RateProfile

Rows = list[tuple[str, str, int, bytes]]  # topic, type, log time, payload


def _rosbags(path: Path, rows: Rows, custom: dict[str, str], storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    for k, v in custom.items():
        writer.set_custom_data(k, v)
    with writer:
        conns: dict[str, Any] = {}
        for topic, msgtype, t, data in rows:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, data)


def _mcap(path: Path, rows: Rows, custom: dict[str, str], compression: str) -> None:
    from mcap.writer import CompressionType, Writer

    store = typestore()
    path.mkdir()
    name = f"{path.name}_0.mcap"
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    with (path / name).open("wb") as f:
        writer = Writer(
            f,
            chunk_size=786_432,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.LZ4,
        )
        writer.start(profile="ros2", library="bench")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic, msgtype, t, data in rows:
            if topic not in channels:
                if msgtype not in schemas:
                    text = store.generate_msgdef(msgtype, ros_version=2)[0].encode()
                    schemas[msgtype] = writer.register_schema(msgtype, "ros2msg", text)
                channels[topic] = writer.register_channel(
                    topic,
                    "cdr",
                    schemas[msgtype],
                    {"offered_qos_profiles": dump_qos([RELIABLE_QOS])},
                )
                types[topic] = msgtype
            writer.add_message(channels[topic], t, data, t)
            counts[topic] = counts.get(topic, 0) + 1
        writer.finish()
    meta = BagMetadata(
        relative_file_paths=(name,),
        topics=tuple(
            TopicRecord(t, types[t], (RELIABLE_QOS,), message_count=n) for t, n in counts.items()
        ),
        starting_time_ns=rows[0][2],
        duration_ns=rows[-1][2] - rows[0][2],
        custom_data=custom,
    )
    (path / "metadata.yaml").write_text(yaml.safe_dump(yaml.safe_load(meta.to_yaml())))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = ap.parse_args()

    from rosbags.rosbag2 import Reader

    work = Path(tempfile.mkdtemp(prefix="bench_bag_paths_"))
    try:
        ours = work / "ours"
        config = GyroConfig(profile=RateProfile("constant", 1.0), publish_rate=args.rate, seed=1)
        simulate_bag(ours, config, duration_s=args.duration)
        with BagReader(ours) as reader:
            custom = reader.read_custom_data()
            raw = reader.read_messages()
        rows: Rows = sorted(
            (
                (topic, r.msgtype, int(t), p)
                for topic, r in raw.items()
                for t, p in zip(r.log_time_ns.tolist(), r.payloads, strict=True)
            ),
            key=lambda row: row[2],
        )
        writers: dict[str, Callable[[Path], None]] = {
            "rosbags-mcap": lambda p: _rosbags(p, rows, custom, "mcap"),
            "rosbags-sqlite3": lambda p: _rosbags(p, rows, custom, "sqlite3"),
            "mcap-zstd": lambda p: _mcap(p, rows, custom, "zstd"),
            "mcap-lz4": lambda p: _mcap(p, rows, custom, "lz4"),
        }
        bags = {"cberb (uncompressed, CRC)": ours}
        for name, write in writers.items():
            bags[name] = work / name
            write(bags[name])
        n = len(rows)
        results: dict[str, dict[str, float]] = {}
        for name, bag in bags.items():

            def baseline(bag: Path = bag) -> None:
                with Reader(bag) as r:
                    count = sum(1 for _ in r.messages())
                assert count == n

            def stream(bag: Path = bag) -> None:
                with BagReader(bag) as reader:
                    count = sum(len(b) for s in reader.iter_batches() for b in s.batches)
                assert count == n

            def replay(bag: Path = bag) -> None:
                replay_bag(bag)

            results[name] = {
                "rosbags_read_msgs_s": n / best_of(baseline, args.repeat),
                "iter_batches_msgs_s": n / best_of(stream, args.repeat),
                "replay_msgs_s": n / best_of(replay, args.repeat),
                "bytes": float(sum(f.stat().st_size for f in bag.iterdir())),
            }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out = {"messages": n, "duration_s": args.duration, "rate_hz": args.rate, "bags": results}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{n} messages ({args.duration:g} s at {args.rate:g} Hz), best of {args.repeat}")
    print(f"{'bag':<28} {'MB':>6} {'rosbags read':>13} {'iter_batches':>13} {'replay':>10}")
    for name, r in results.items():
        print(
            f"{name:<28} {r['bytes'] / 1e6:>6.1f} {r['rosbags_read_msgs_s']:>13,.0f} "
            f"{r['iter_batches_msgs_s']:>13,.0f} {r['replay_msgs_s']:>10,.0f}"
        )


if __name__ == "__main__":
    main()
