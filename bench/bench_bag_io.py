"""Benchmark: bag writing and reading of Vector3Stamped against the rosbags baseline.

Baselines measured in the same run on the same data: (a) ``rosbags.rosbag2.Writer``
(MCAP storage) with one ``write`` per already-serialised message, (c) ``rosbags``
``Reader.messages()`` iterated without deserialisation. Compared paths: (b) cberb's
``BagWriter.write_many`` including bulk CDR encoding, (d) ``BagReader.read_messages``
plus ``decode_vector3_stamped``. Per-message typestore serialise/deserialise rates are
printed for reference. Targets: write >= 200k msgs/s and >= 0.75 x (a); read (with
decode) >= 300k msgs/s and >= 0.75 x (c). Each figure is the best of ``--repeat`` runs.

    python bench/bench_bag_io.py [--messages 200000] [--batch 10000] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from _timing import best_of  # bench/ is on sys.path when run as a script

from cberb_ros.bags import (
    VECTOR3_STAMPED,
    BagReader,
    BagWriter,
    decode_vector3_stamped,
    encode_vector3_stamped,
    split_rows,
)
from cberb_ros.bags.cdr import typestore

TOPIC = "/gyro/rate"
FRAME_ID = "gyro_link"
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = 1_000_000  # 1 kHz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--batch", type=int, default=10_000, help="messages per write_many call")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = ap.parse_args()
    n = args.messages

    rng = np.random.default_rng(1)
    stamp_ns = T0_NS + np.arange(n, dtype=np.int64) * PERIOD_NS
    xyz = rng.normal(size=(n, 3))
    serialized = split_rows(encode_vector3_stamped(stamp_ns, FRAME_ID, xyz))
    stamps = stamp_ns.tolist()
    store = typestore()
    work = Path(tempfile.mkdtemp(prefix="bench_bag_io_"))
    counter = iter(range(10**9))

    def fresh(name: str) -> Path:
        path = work / f"{name}{next(counter)}"
        shutil.rmtree(path, ignore_errors=True)
        return path

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    rosbags_bag = work / "rosbags_ref"
    cberb_bag = work / "cberb_ref"

    def rosbags_write(path: Path | None = None) -> None:
        with Writer(path or fresh("rw"), version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conn = w.add_connection(TOPIC, VECTOR3_STAMPED, typestore=store)
            write = w.write
            for t, data in zip(stamps, serialized, strict=True):
                write(conn, t, data)

    def cberb_write(path: Path | None = None) -> None:
        with BagWriter(path or fresh("cw")) as bag:
            bag.add_topic(TOPIC, VECTOR3_STAMPED)
            for i in range(0, n, args.batch):
                s = stamp_ns[i : i + args.batch]
                bag.write_many(
                    TOPIC, s, encode_vector3_stamped(s, FRAME_ID, xyz[i : i + args.batch])
                )

    rosbags_write(rosbags_bag)
    cberb_write(cberb_bag)

    def rosbags_read(path: Path) -> Callable[[], None]:
        def run() -> None:
            count = 0
            with Reader(path) as r:
                for _conn, _t, _data in r.messages():
                    count += 1
            assert count == n

        return run

    def cberb_read(path: Path) -> Callable[[], None]:
        def run() -> None:
            raw = BagReader(path).read_messages([TOPIC])[TOPIC]
            batch = decode_vector3_stamped(raw.payloads)
            assert batch.xyz.shape == (n, 3)

        return run

    # Correctness before speed: both paths see the same values.
    check = decode_vector3_stamped(BagReader(cberb_bag).read_messages([TOPIC])[TOPIC].payloads)
    np.testing.assert_array_equal(check.xyz, xyz)
    np.testing.assert_array_equal(check.stamp_ns, stamp_ns)

    ref_n = min(n, 20_000)
    msg_type = store.types[VECTOR3_STAMPED]
    header, time_t = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    vec3 = store.types["geometry_msgs/msg/Vector3"]
    objs = [
        msg_type(header(time_t(t // 10**9, t % 10**9), FRAME_ID), vec3(*v))
        for t, v in zip(stamps[:ref_n], xyz[:ref_n].tolist(), strict=True)
    ]

    t = {
        "rosbags_write": best_of(rosbags_write, args.repeat),
        "cberb_write": best_of(cberb_write, args.repeat),
        "rosbags_read": best_of(rosbags_read(cberb_bag), args.repeat),
        "cberb_read_decode": best_of(cberb_read(cberb_bag), args.repeat),
        "rosbags_read_own_bag": best_of(rosbags_read(rosbags_bag), args.repeat),
        "cberb_read_decode_rosbags_bag": best_of(cberb_read(rosbags_bag), args.repeat),
        "typestore_serialize": best_of(
            lambda: [store.serialize_cdr(o, VECTOR3_STAMPED) for o in objs], 1
        ),
        "typestore_deserialize": best_of(
            lambda: [store.deserialize_cdr(b, VECTOR3_STAMPED) for b in serialized[:ref_n]], 1
        ),
    }
    shutil.rmtree(work, ignore_errors=True)
    counts = {k: (ref_n if k.startswith("typestore") else n) for k in t}
    rate = {k: counts[k] / v for k, v in t.items()}
    result = {
        "messages": n,
        "batch": args.batch,
        "rates_msgs_s": rate,
        "write_ratio": rate["cberb_write"] / rate["rosbags_write"],
        "read_ratio": rate["cberb_read_decode"] / rate["rosbags_read"],
    }
    result["targets_met"] = bool(
        rate["cberb_write"] >= 200_000
        and result["write_ratio"] >= 0.75
        and rate["cberb_read_decode"] >= 300_000
        and result["read_ratio"] >= 0.75
    )
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{n} Vector3Stamped messages, frame_id {FRAME_ID!r}, batch {args.batch}")
    print(f"{'path':<44} {'msgs/s':>12}")
    labels = {
        "rosbags_write": "(a) rosbags Writer.write per message",
        "cberb_write": "(b) BagWriter.write_many + bulk encode",
        "rosbags_read": "(c) rosbags Reader.messages (cberb bag)",
        "cberb_read_decode": "(d) BagReader + bulk decode (cberb bag)",
        "rosbags_read_own_bag": "    rosbags Reader.messages (rosbags bag)",
        "cberb_read_decode_rosbags_bag": "    BagReader + bulk decode (rosbags bag)",
        "typestore_serialize": "    typestore.serialize_cdr per message",
        "typestore_deserialize": "    typestore.deserialize_cdr per message",
    }
    for key, label in labels.items():
        print(f"{label:<44} {rate[key]:>12,.0f}")
    print(f"write ratio (b)/(a) {result['write_ratio']:.2f}  (target >= 0.75, b >= 200k)")
    print(f"read ratio  (d)/(c) {result['read_ratio']:.2f}  (target >= 0.75, d >= 300k)")
    print("targets met" if result["targets_met"] else "TARGETS MISSED")


if __name__ == "__main__":
    main()
