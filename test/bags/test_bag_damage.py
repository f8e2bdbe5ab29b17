"""Damaged bags: repair keeps every intact chunk byte for byte and nothing that fails a CRC.

The reference bags are a simulated gyro bag in small chunks, written by this package's
writer (uncompressed chunks with CRCs) and by ``mcap``'s writer as rosbag2 does (zstd).
Damage is random: flipped bits, overwritten blocks, a cut at any byte, a missing or broken
metadata.yaml, alone or together. An independent map of the undamaged file (``_oracle``)
says which chunks stay intact; after ``cberb bag-repair`` the ``mcap`` reader (CRCs
checked) must find every message of those chunks and nothing else, ``rosbags`` the same
messages, and no command may end in a traceback. ``make soak`` runs many more cases.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from _foreign import write_ros2_mcap
from _oracle import FileMap, expect, map_file
from hypothesis import HealthCheck, Phase, example, given, seed, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader, ReaderError

from cberb_ros import cli
from cberb_ros.bags import BagReader, BagWriter
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.interfaces import GYRO_TOPICS, MODAL_FREQUENCIES
from cberb_ros.sensor import RateProfile

# No shrinking: a case takes a quarter of a second, and the failing damage as drawn is
# readable enough (offsets, lengths, the cut). Hypothesis prints the failing case and the
# blob that replays it (@reproduce_failure); the soak draws from a fixed seed, so a failure
# replays with the same CBERB_SOAK_SEED (another seed draws other cases).
SHORT = settings(
    max_examples=60,
    deadline=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    print_blob=True,
)
LONG = settings(SHORT, max_examples=1500)
SOAK_SEED = int(os.environ.get("CBERB_SOAK_SEED", "19"))
CONFIG = GyroConfig(profile=RateProfile("sine", 2.0, 1.0), publish_rate=200.0, seed=9)


class _Refs(dict):  # type: ignore[type-arg]
    """The reference bags; a short repr keeps hypothesis' reports readable."""

    def __repr__(self) -> str:
        return f"<references {sorted(self)}>"


@pytest.fixture(scope="module")
def references(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    root = tmp_path_factory.mktemp("damage")
    ours = root / "ours"
    simulate_bag(ours, CONFIG, duration_s=2.0, chunk_size_bytes=4096)
    with BagReader(ours) as reader:
        raw = reader.read_messages(list(GYRO_TOPICS))
        custom = reader.read_custom_data()
    messages = {t: (r.msgtype, r.log_time_ns, r.payloads) for t, r in raw.items()}
    theirs = write_ros2_mcap(root / "theirs", messages, custom, compression="zstd", chunk_size=8192)
    # The same messages topic by topic, chunks by size alone: chunks of one channel's equal
    # records, as a writer that batches by topic makes them (the reader's fast path).
    by_topic = root / "by-topic"
    with BagWriter(by_topic, chunk_size_bytes=4096, chunk_duration_ns=None) as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        for topic, (msgtype, log_time_ns, payloads) in messages.items():
            writer.add_topic(topic, msgtype)
            writer.write_many(topic, log_time_ns, payloads)
    out = _Refs()
    for name, bag in (("ours", ours), ("rosbag2-zstd", theirs), ("ours-by-topic", by_topic)):
        (mcap_file,) = bag.glob("*.mcap")
        fmap = map_file(mcap_file)
        assert len(fmap.chunks) > 20
        out[name] = {
            "bag": bag,
            "file": mcap_file.name,
            "data": mcap_file.read_bytes(),
            "meta": (bag / "metadata.yaml").read_text(),
            "map": fmap,
        }
    return out


def _damaged_copy(
    ref: dict[str, Any], target: Path, damage: dict[str, Any]
) -> tuple[set[int], int]:
    """Write the reference with ``damage`` applied; the changed byte offsets and the length."""
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    data = bytearray(ref["data"])
    rng = np.random.default_rng(damage["seed"])
    for offset, bit in damage["flips"]:
        data[offset % len(data)] ^= 1 << bit
    for offset, length, fill in damage["blocks"]:
        a = offset % len(data)
        b = min(len(data), a + length)
        if fill == "random":
            data[a:b] = rng.integers(0, 256, b - a, dtype=np.uint8).tobytes()
        else:
            data[a:b] = bytes([0 if fill == "zero" else 0xFF]) * (b - a)
    cut = min(damage["cut"], len(data))
    data = data[:cut]
    original = ref["data"]
    changed = {i for i in range(cut) if data[i] != original[i]}
    (target / ref["file"]).write_bytes(bytes(data))
    meta = damage["meta"]
    text = ref["meta"]
    if meta == "garbage":
        text = "rosbag2_bagfile_information: [unclosed\n"
    elif meta == "truncated":
        text = text[: len(text) // 3]
    elif meta == "wrong_counts":
        info = yaml.safe_load(text)
        for entry in info["rosbag2_bagfile_information"]["topics_with_message_count"]:
            entry["message_count"] = 7
        text = yaml.safe_dump(info)
    elif meta == "wrong_types":
        info = yaml.safe_load(text)
        info["rosbag2_bagfile_information"]["relative_file_paths"] = 42
        text = yaml.safe_dump(info)
    if meta != "missing":
        (target / "metadata.yaml").write_text(text)
    return changed, cut


def damages(size: int) -> st.SearchStrategy[dict[str, Any]]:
    return st.fixed_dictionaries(
        {
            "flips": st.lists(st.tuples(st.integers(0, size - 1), st.integers(0, 7)), max_size=6),
            "blocks": st.lists(
                st.tuples(
                    st.integers(0, size - 1),
                    st.integers(1, 3000),
                    st.sampled_from(["zero", "random", "ff"]),
                ),
                max_size=2,
            ),
            "cut": st.one_of(st.just(FULL), st.just(FULL), st.integers(0, size)),
            "meta": st.sampled_from(
                ["keep", "keep", "missing", "garbage", "truncated", "wrong_counts", "wrong_types"]
            ),
            "seed": st.integers(0, 2**32 - 1),
        }
    )


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _mcap_messages(path: Path) -> list[tuple[int, int, bytes]]:
    with path.open("rb") as f:
        return [
            (m.channel_id, m.log_time, bytes(m.data))
            for _, _, m in make_reader(f, validate_crcs=True).iter_messages()
        ]


def check_repair(
    ref: dict[str, Any], bag: Path, changed: set[int], cut: int, capsys: Any
) -> dict[str, Any]:
    """Repair ``bag`` and hold the result against the oracle; returns the repair JSON."""
    fmap: FileMap = ref["map"]
    want = expect(fmap, changed, cut, (bag / ref["file"]).read_bytes())
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    if code == 2:
        # Only a file no longer recognisable as MCAP is refused; it then held nothing intact.
        assert len(err.strip().splitlines()) == 1 and "not an MCAP file" in err, err
        assert not want.must
        return {}
    assert code == 0, err
    report = json.loads(out)
    assert not list(bag.glob("*.repairing"))
    got = _mcap_messages(bag / ref["file"])
    assert len(got) == len(set(got)), "no message twice"
    got_set = set(got)
    assert want.must <= got_set, f"{len(want.must - got_set)} intact messages lost"
    assert got_set <= want.may, f"{len(got_set - want.may)} messages that fail a CRC passed on"
    assert report["message_count"] == len(got)
    try:
        with Reader(bag) as reader:
            theirs = sorted((c.topic, t, bytes(d)) for c, t, d in reader.messages())
    except (ReaderError, KeyError):
        # A schema or channel record that damage turned into another valid one (an
        # encoding name, where nothing holds a copy to compare): valid MCAP, kept as it
        # reads, but rosbags takes CDR with ROS 2 schemas only.
        assert want.definitions_touched
        return _repair_again(bag, report, len(got), capsys)
    assert len(theirs) == len(got)
    if not want.definitions_touched:
        ours = sorted((fmap.channel_topic[c], t, d) for c, t, d in got)
        assert ours == theirs
    files = report["files"]
    assert len(files) == 1 and files[0]["file"].endswith(ref["file"])
    if want.detectable and (changed or cut < len(ref["data"])):
        assert report["was_damaged"]
    return _repair_again(bag, report, len(got), capsys)


def _repair_again(bag: Path, report: dict[str, Any], n: int, capsys: Any) -> dict[str, Any]:
    """Repairing a repaired bag changes nothing."""
    again = json.loads(_run(capsys, "bag-repair", str(bag), "--json")[1])
    assert not again["was_damaged"] and again["message_count"] == n
    return report


@pytest.mark.parametrize("name", ["ours", "rosbag2-zstd"])
def test_one_flipped_bit_in_one_chunk(
    name: str, references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = references[name]
    fmap = ref["map"]
    chunk = next(c for c in fmap.chunks if any(m[0] == 2 for m in c.messages))
    bag = tmp_path / "bag"
    offset = (chunk.data_start + chunk.end) // 2
    damage = {"flips": [(offset, 3)], "blocks": [], "cut": 10**9, "meta": "keep", "seed": 0}
    changed, cut = _damaged_copy(ref, bag, damage)

    # Replay reads around the damage: a warning, `damaged` in the JSON, exit 0.
    code, out, err = _run(capsys, "replay", str(bag), "--json")
    assert code == 0, err
    result = json.loads(out)
    damaged = result["damaged"]
    assert damaged["chunks"] == 1
    (where,) = damaged["byte_ranges"]
    assert (where["start"], where["end"]) == (chunk.start, chunk.end)
    assert "CRC" in where["reason"] or "decompress" in where["reason"]
    lost = {}
    for cid, _t, _d in chunk.messages:
        topic = fmap.channel_topic[cid]
        lost[topic] = lost.get(topic, 0) + 1
    assert damaged["messages_lost"] == lost
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "damaged bag" in lines[0] and str(chunk.start) in lines[0]
    assert result["samples"] == 400 - lost.get(MODAL_FREQUENCIES, 0)

    report = check_repair(ref, bag, changed, cut, capsys)
    (file_report,) = report["files"]
    assert file_report["damaged_chunks"] == 1 and file_report["rewritten"]
    assert file_report["messages_lost"] == lost
    assert report["message_count"] == sum(len(c.messages) for c in fmap.chunks) - len(
        chunk.messages
    )
    # The repaired bag: every reader takes it, mcap-ros2-support decodes it, replay is clean.
    with (bag / ref["file"]).open("rb") as f:
        decoded = sum(
            1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        )
    assert decoded == report["message_count"]
    code, out, err = _run(capsys, "replay", str(bag), "--json")
    assert code == 0 and err == "" and json.loads(out)["damaged"] is None
    if name == "rosbag2-zstd":  # chunks are copied as they were stored
        with (bag / ref["file"]).open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}


def test_message_index_pointing_elsewhere_is_rebuilt(
    references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A flipped high bit in a message index's offset: no CRC covers it, the records do."""
    ref = references["ours-by-topic"]
    # A chunk of one channel's equal records: the reader's fast path, which reads them
    # where they tile the chunk.
    chunk = next(c for c in ref["map"].chunks if len({m[0] for m in c.messages}) == 1)
    data = ref["data"]
    assert data[chunk.end] == 0x07  # the chunk's message index follows it
    at = chunk.end + 9 + 2 + 4 + 16 * 2 + 8 + 6  # third entry's offset, its seventh byte
    bag = tmp_path / "bag"
    damage = {"flips": [(at, 7)], "blocks": [], "cut": 10**9, "meta": "keep", "seed": 0}
    changed, cut = _damaged_copy(ref, bag, damage)
    report = check_repair(ref, bag, changed, cut, capsys)
    assert report["was_damaged"] and report["files"][0]["damaged_chunks"] == 0
    assert any("message index" in r["reason"] for r in report["files"][0]["byte_ranges"])


def test_broken_length_field_resynchronises(
    references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A chunk whose length field is hit loses its framing; the next chunk is found again."""
    ref = references["ours"]
    chunk = ref["map"].chunks[5]
    bag = tmp_path / "bag"
    damage = {"flips": [(chunk.start + 2, 5)], "blocks": [], "cut": 10**9, "meta": "keep"}
    changed, cut = _damaged_copy(ref, bag, {**damage, "seed": 0})
    report = check_repair(ref, bag, changed, cut, capsys)
    assert report["files"][0]["byte_ranges"]


def test_nothing_of_the_frequencies_left(
    references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = references["ours"]
    fmap = ref["map"]
    blocks = [
        (c.data_start + 10, 20, "zero") for c in fmap.chunks if any(m[0] == 2 for m in c.messages)
    ]
    bag = tmp_path / "bag"
    _damaged_copy(
        ref, bag, {"flips": [], "blocks": blocks, "cut": 10**9, "meta": "keep", "seed": 1}
    )
    code, out, err = _run(capsys, "replay", str(bag), "--json")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "nothing of /modal_frequencies" in err


@pytest.mark.parametrize("meta", ["keep", "missing"])
def test_channel_without_its_schema_in_a_truncated_file(
    meta: str, references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A CDR channel whose schema id reads 0 (one bit) where no summary holds its copy.

    Under the ros2 profile a CDR channel needs a schema, so the record is damaged: repair
    links it to the schema of the type metadata.yaml declares, or, without metadata.yaml,
    drops the channel and reports its messages lost.
    """
    ref = references["ours"]
    data = ref["data"]
    topic = b"/spin_rate_cmd"
    at = data.find(struct.pack("<I", len(topic)) + topic) - 2  # the channel's schema id
    assert data[at - 11] == 0x04 and data[at] == 1 and data[at + 1] == 0
    bag = tmp_path / "bag"
    cut = ref["map"].chunks[-1].start  # no summary: the data section's copy is the only one
    damage = {"flips": [(at, 0)], "blocks": [], "cut": cut, "meta": meta, "seed": 0}
    changed, cut = _damaged_copy(ref, bag, damage)
    report = check_repair(ref, bag, changed, cut, capsys)
    lost = report["files"][0]["messages_lost"]
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    if meta == "keep":
        assert counts[topic.decode()] > 0 and not lost.get(topic.decode())
        assert any("linked to schema" in r["reason"] for r in report["files"][0]["byte_ranges"])
    else:
        assert not counts.get(topic.decode()) and lost[topic.decode()] > 0


def test_broken_metadata_yaml(
    references: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = references["ours"]
    bag = tmp_path / "bag"
    _damaged_copy(ref, bag, {"flips": [], "blocks": [], "cut": 10**9, "meta": "garbage", "seed": 0})
    code, out, err = _run(capsys, "replay", str(bag), "--json")
    assert code == 0, err
    assert "metadata.yaml" in err and f"cberb bag-repair {bag}" in err
    assert json.loads(out)["operating_point_from"] == "custom_data"  # from the MCAP record
    code, out, err = _run(capsys, "bag-repair", str(bag), "--json")
    report = json.loads(out)
    assert report["was_damaged"] and "metadata.yaml" in report["metadata_problem"]
    assert report["rewritten_files"] == []
    with Reader(bag) as reader:  # rosbags needs the rebuilt metadata.yaml
        total = sum(len(c.messages) for c in ref["map"].chunks)
        assert reader.message_count == report["message_count"] == total
        assert reader.storage.metadata.custom["cberb_ros.source"] == "simulate"
    assert _run(capsys, "replay", str(bag), "--json")[2] == ""


def _property(
    name: str,
    damage: dict[str, Any],
    references: dict[str, Any],
    tmp_path: Path,
    capsys: Any,
) -> None:
    ref = references[name]
    bag = tmp_path / "p"
    changed, cut = _damaged_copy(ref, bag, damage)
    # Replay of the damaged bag: a replay or one line, never a traceback.
    code, _out, err = _run(capsys, "replay", str(bag), "--json", "--no-allan")
    assert code in (0, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
    check_repair(ref, bag, changed, cut, capsys)


SIZE = 420_000  # about the size of both references; offsets wrap around the real size
FULL = 10**9  # a cut beyond the end: the whole file


# A make soak failure: byte 53 is the first schema record's id (in another version's file,
# the header's library string); no CRC covers either. Flipped, the schema record defines
# an id nothing uses, which is valid MCAP: nothing to detect, nothing lost.
UNDETECTABLE = {"flips": [(53, 3), (5, 0), (5, 0)], "blocks": [], "meta": "keep", "seed": 0}


@pytest.mark.parametrize("name", ["ours", "rosbag2-zstd"])
@SHORT
@given(damage=damages(SIZE))
@example(damage={**UNDETECTABLE, "cut": 10**9})
def test_random_damage(
    name: str,
    damage: dict[str, Any],
    references: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    _property(name, damage, references, tmp_path, capsys)


@pytest.mark.slow
@pytest.mark.timeout(3600)  # 1500 cases of a quarter of a second each
@pytest.mark.parametrize("name", ["ours", "rosbag2-zstd"])
@LONG
@seed(SOAK_SEED)
@given(damage=damages(SIZE))
def test_random_damage_long(
    name: str,
    damage: dict[str, Any],
    references: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    _property(name, damage, references, tmp_path, capsys)
