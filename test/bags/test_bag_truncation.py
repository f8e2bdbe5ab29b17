"""Truncated .mcap files: exact prefix recovery at many byte offsets, and repair."""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2 import Reader

from cberb_ros.bags import (
    IMU,
    VECTOR3_STAMPED,
    BagReader,
    BagWriter,
    decode_imu,
    decode_vector3_stamped,
    encode_imu,
    encode_vector3_stamped,
    repair_bag,
    split_rows,
)

N_RATE, N_IMU = 3000, 300
T0_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A finished bag, plus for every chunk the byte where it ends and what it holds."""
    rng = np.random.default_rng(11)
    rate_t = T0_NS + np.arange(N_RATE, dtype=np.int64) * 1_000_000
    xyz = rng.normal(size=(N_RATE, 3))
    imu_t = T0_NS + np.arange(N_IMU, dtype=np.int64) * 10_000_000 + 1
    imu_v = rng.normal(size=(N_IMU, 37))
    imu_rows = split_rows(encode_imu(imu_t, "imu", *np.split(imu_v, [4, 13, 16, 25, 28], axis=1)))
    path = tmp_path_factory.mktemp("ref") / "ref"
    with BagWriter(path, chunk_size_bytes=4096) as bag:
        bag.add_topic("/rate", VECTOR3_STAMPED)
        bag.add_topic("/imu", IMU)
        bag.set_custom_data("operating_point", '{"vdc_drive": 10.0}')
        for k in range(0, N_RATE, 100):
            s = rate_t[k : k + 100]
            bag.write_many("/rate", s, encode_vector3_stamped(s, "gyro", xyz[k : k + 100]))
            for i in range(k // 10, k // 10 + 10):
                bag.write("/imu", int(imu_t[i]), imu_rows[i])
    data = (path / "ref_0.mcap").read_bytes()
    # Independent expectation: walk the complete file with the mcap package.
    chunk_ends: list[tuple[int, Counter[str]]] = []
    topics: dict[int, str] = {}
    with (path / "ref_0.mcap").open("rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if type(record).__name__ == "Channel":
                topics[record.id] = record.topic
            if isinstance(record, Chunk):
                counts = Counter(
                    topics[m.channel_id]
                    for m in breakup_chunk(record)
                    if type(m).__name__ == "Message"
                )
                chunk_ends.append((f.tell(), counts))
    assert len(chunk_ends) > 20
    return {
        "path": path,
        "data": data,
        "chunk_ends": chunk_ends,
        "rate_t": rate_t,
        "xyz": xyz,
        "imu_t": imu_t,
        "imu_v": imu_v,
    }


def _expected(reference: dict, cut: int) -> dict[str, int]:
    total: Counter[str] = Counter({"/rate": 0, "/imu": 0})
    for end, counts in reference["chunk_ends"]:
        if end <= cut:
            total.update(counts)
    return dict(total)


def _truncated_bag(reference: dict, target: Path, cut: int) -> Path:
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    shutil.copy(reference["path"] / "metadata.yaml", target / "metadata.yaml")
    (target / "ref_0.mcap").write_bytes(reference["data"][:cut])
    return target


def _check_prefix(reference: dict, reader: BagReader, expected: dict[str, int]) -> None:
    raw = reader.read_messages()
    n_rate, n_imu = len(raw["/rate"]), len(raw["/imu"])
    assert {"/rate": n_rate, "/imu": n_imu} == expected
    np.testing.assert_array_equal(raw["/rate"].log_time_ns, reference["rate_t"][:n_rate])
    np.testing.assert_array_equal(
        decode_vector3_stamped(raw["/rate"].payloads).xyz, reference["xyz"][:n_rate]
    )
    imu = decode_imu(raw["/imu"].payloads)
    np.testing.assert_array_equal(imu.stamp_ns, reference["imu_t"][:n_imu])
    np.testing.assert_array_equal(imu.angular_velocity_rad_s, reference["imu_v"][:n_imu, 13:16])


def _offsets(reference: dict) -> list[int]:
    size = len(reference["data"])
    near_ends = [e + d for e, _ in reference["chunk_ends"] for d in (-1, 0, 1)]
    return sorted({*range(0, 64), *near_ends, *range(size - 80, size)} & set(range(size)))


def test_every_chunk_boundary_and_the_edges(reference: dict, tmp_path: Path) -> None:
    """Around every chunk end, in the header and in the summary: exact prefix, no exception."""
    for cut in _offsets(reference):
        bag = _truncated_bag(reference, tmp_path / "t", cut)
        with BagReader(bag) as reader:
            assert reader.truncated, cut
            expected = _expected(reference, cut)
            assert reader.recovered_message_count == sum(expected.values()), cut
            assert {n: t.message_count for n, t in reader.topics.items()} == expected
            _check_prefix(reference, reader, expected)
            assert f"{cut} bytes" in str(reader.truncations[0])


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.floats(0.0, 1.0, exclude_max=True))
def test_arbitrary_offsets(reference: dict, tmp_path: Path, fraction: float) -> None:
    cut = int(fraction * len(reference["data"]))
    f = tmp_path / "bare.mcap"
    f.write_bytes(reference["data"][:cut])  # a bare file, no metadata.yaml
    with BagReader(f) as reader:
        assert reader.truncated
        expected = _expected(reference, cut)
        got = {n: t.message_count for n, t in reader.topics.items()}
        assert got == {k: v for k, v in expected.items() if k in got}
        if sum(expected.values()):
            _check_prefix(reference, reader, expected)


def test_complete_file_is_not_truncated(reference: dict, tmp_path: Path) -> None:
    bag = _truncated_bag(reference, tmp_path / "full", len(reference["data"]))
    with BagReader(bag) as reader:
        assert not reader.truncated
        _check_prefix(reference, reader, {"/rate": N_RATE, "/imu": N_IMU})


@pytest.mark.parametrize("where", [0.0, 0.37, 0.5, 0.91, "summary", "footer"])
def test_repair(reference: dict, tmp_path: Path, where: float | str) -> None:
    data = reference["data"]
    last_chunk_end = reference["chunk_ends"][-1][0]
    if where == "summary":
        cut = (last_chunk_end + len(data)) // 2
    elif where == "footer":
        cut = len(data) - 10
    else:
        cut = int(float(where) * len(data))
    bag = _truncated_bag(reference, tmp_path / "r", cut)
    expected = _expected(reference, cut)

    report = repair_bag(bag)
    assert report.was_damaged
    assert dict(report.messages_per_topic) == expected
    assert report.damaged_files == (bag / "ref_0.mcap.damaged",)
    assert (bag / "ref_0.mcap.damaged").read_bytes() == data[:cut]
    assert report.truncations[0].recovered_message_count == sum(expected.values())

    # The repaired bag is a normal bag for rosbags and for BagReader.
    with Reader(bag) as reader:
        assert reader.message_count == sum(expected.values())
        assert reader.storage.metadata.custom == {"operating_point": '{"vdc_drive": 10.0}'}
        if sum(expected.values()):
            assert reader.start_time == T0_NS
    with BagReader(bag) as reader:
        assert not reader.truncated
        _check_prefix(reference, reader, expected)
    with (bag / "ref_0.mcap").open("rb") as f:
        assert type(list(StreamReader(f, validate_crcs=True).records)[-1]).__name__ == "Footer"

    # Repairing again changes nothing.
    again = repair_bag(bag)
    assert not again.was_damaged
    assert dict(again.messages_per_topic) == expected
    assert sorted(p.name for p in bag.iterdir()) == [
        "metadata.yaml",
        "ref_0.mcap",
        "ref_0.mcap.damaged",
    ]


def test_unfinished_writer_is_readable_up_to_its_last_flushed_chunk(tmp_path: Path) -> None:
    t = np.arange(5000, dtype=np.int64) * 1000
    xyz = np.column_stack([np.arange(5000.0)] * 3)
    bag = BagWriter(tmp_path / "live", chunk_size_bytes=4096)
    bag.add_topic("/rate", VECTOR3_STAMPED)
    bag.write_many("/rate", t, encode_vector3_stamped(t, "f", xyz))
    flushed = bag.flushed_message_count
    assert 0 < flushed < 5000 and 5000 - flushed <= 4096 // 75
    with BagReader(tmp_path / "live") as reader:  # while the writer is still open
        assert reader.truncated
        raw = reader.read_messages(["/rate"])["/rate"]
    assert len(raw) == flushed
    np.testing.assert_array_equal(decode_vector3_stamped(raw.payloads).xyz, xyz[:flushed])
    bag.flush()
    assert bag.flushed_message_count == 5000
    assert BagReader(tmp_path / "live").recovered_message_count == 5000
    bag.finish()
    assert not BagReader(tmp_path / "live").truncated
