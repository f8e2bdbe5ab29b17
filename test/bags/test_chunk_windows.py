"""Chunks as time windows: one damaged chunk costs one window of each topic, never a topic.

``cberb simulate`` closes a chunk after every window of samples (0.5 s of log time by
default, fewer samples where the chunk size fills first), each holding every topic of its
window; a writer fed message by message (``cberb record``) closes one before a message
would stretch it past 0.5 s. Seeded damage of a sample bag then loses at most one
window's messages of a topic per damaged chunk, and the repaired bag replays.
"""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from cberb_ros.bags import BagReader, BagWriter, repair_bag
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.interfaces import DIAGNOSTICS, GYRO_TOPICS
from cberb_ros.sensor import RateProfile

BAGS = Path(__file__).resolve().parents[2] / "bags"
WINDOW_NS = 500_000_000


def _index(mcap_file: Path) -> list:
    with mcap_file.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [summary.channels, summary.chunk_indexes]


def _chunks(mcap_file: Path) -> list[tuple[int, int, set[str]]]:
    """(start, end, topics) of every chunk, from the summary (``mcap``'s reader)."""
    channels, indexes = _index(mcap_file)
    topic = {cid: ch.topic for cid, ch in channels.items()}
    return [
        (ci.message_start_time, ci.message_end_time, {topic[c] for c in ci.message_index_offsets})
        for ci in indexes
    ]


@pytest.mark.parametrize("rate_hz", [100.0, 1000.0])
def test_simulate_writes_every_topic_of_a_window_into_one_chunk(
    tmp_path: Path, rate_hz: float
) -> None:
    config = GyroConfig(profile=RateProfile("sine", 2.0, 1.0), publish_rate=rate_hz, seed=4)
    simulate_bag(tmp_path / "bag", config, duration_s=3.0)
    (mcap_file,) = (tmp_path / "bag").glob("*.mcap")
    chunks = _chunks(mcap_file)
    assert len(chunks) >= 6
    every = set(GYRO_TOPICS) - {DIAGNOSTICS}
    for start, end, topics in chunks:
        assert end - start <= WINDOW_NS
        assert every <= topics, (start, topics)
    # Windows follow each other in time: no topic's messages reach back into an earlier one.
    assert all(b[0] > a[1] for a, b in itertools.pairwise(chunks))


def test_the_chunks_do_not_depend_on_the_block_size(tmp_path: Path) -> None:
    config = GyroConfig(profile=RateProfile("step", 20.0, 1.0), publish_rate=200.0, seed=5)
    simulate_bag(tmp_path / "a", config, duration_s=2.0)
    simulate_bag(tmp_path / "b", config, duration_s=2.0, block=37)
    (fa,) = (tmp_path / "a").glob("*.mcap")
    (fb,) = (tmp_path / "b").glob("*.mcap")
    assert _chunks(fa) == _chunks(fb)


def test_a_message_by_message_writer_closes_chunks_by_time(tmp_path: Path) -> None:
    """As `cberb record` writes: messages of three topics interleaved as they arrive."""
    bag = tmp_path / "rec"
    topics = ["/a", "/b", "/c"]
    with BagWriter(bag) as writer:
        for t in topics:
            writer.add_topic(t, "std_msgs/msg/Empty")
        for k in range(300):  # 3 s at 100 Hz
            for t in topics:
                writer.write(t, 1_000_000_000 + k * 10_000_000, b"\x00\x01\x00\x00")
    chunks = _chunks(next(bag.glob("*.mcap")))
    assert len(chunks) == 6
    assert all(
        end - start <= WINDOW_NS and topics_ == set(topics) for start, end, topics_ in chunks
    )


def _lost(before: dict[str, np.ndarray], bag: Path) -> dict[str, int]:
    with BagReader(bag) as reader:
        after = {t: r.log_time_ns for t, r in reader.read_messages(list(before)).items()}
    return {
        t: int(np.setdiff1d(before[t], after.get(t, np.array([], np.int64))).size) for t in before
    }


CASES = [(kind, seed) for kind in ("flip", "block", "cut") for seed in range(8)]


@pytest.mark.parametrize(("kind", "seed"), CASES, ids=[f"{k}-{s}" for k, s in CASES])
def test_seeded_damage_costs_at_most_one_window(tmp_path: Path, kind: str, seed: int) -> None:
    """24 seeded cases of bags/sine_mode_matched: flips, overwritten blocks, truncations."""
    src = BAGS / "sine_mode_matched"
    bag = tmp_path / "bag"
    shutil.copytree(src, bag)
    (mcap_file,) = bag.glob("*.mcap")
    with BagReader(src) as reader:
        before = {t: r.log_time_ns for t, r in reader.read_messages().items()}
    _, indexes = _index(mcap_file)
    data = bytearray(mcap_file.read_bytes())
    rng = np.random.default_rng(seed)
    # Damage inside the data section (after the header, before the summary).
    lo, hi = 64, int(len(data) * 0.8)
    windows = 1
    if kind == "flip":
        at = int(rng.integers(lo, hi))
        data[at] ^= 1 << int(rng.integers(0, 8))
    elif kind == "block":
        at = int(rng.integers(lo, hi))
        data[at : at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
        windows = 2  # a block may straddle two chunks
    else:
        at = int(rng.integers(len(data) // 5, len(data)))
        del data[at:]
    mcap_file.write_bytes(bytes(data))
    repair_bag(bag)
    with Reader(bag) as reader:  # rosbags reads the repaired bag
        assert sum(1 for _ in reader.messages()) > 0
    lost = _lost(before, bag)
    per_chunk = 51  # at most 0.5 s of a 100 Hz topic
    if kind == "cut":
        # A cut keeps every chunk that ends before it: only messages after those are lost.
        kept = [ci for ci in indexes if ci.chunk_start_offset + ci.chunk_length <= at]
        kept_until = max((ci.message_end_time for ci in kept), default=-1)
        for topic, n in lost.items():
            assert n <= int(np.count_nonzero(before[topic] > kept_until)), (topic, n)
    else:
        for topic, n in lost.items():
            assert n <= windows * per_chunk, (topic, n, lost)
    result = replay_bag(bag)  # the repaired bag replays
    assert result.metrics["errors"]["offline"] is not None
