"""Every valid MCAP of the conformance matrix reads in full, surveys clean and is left alone.

The files are written byte by byte by ``_mcap_matrix`` (the MCAP conformance suite's
feature matrix over its inputs, and the project's own inputs: several topics, unknown and
empty encodings and profiles, schemaless channels, out-of-order log times, chunks of a few
messages, zstd and lz4). For each: the package's reader yields exactly the messages the
``mcap`` library's reader yields (topic, log time, publish time, sequence, data) in
log-time order, the full survey finds nothing damaged, and ``bag-repair`` leaves the
file's bytes as they were.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from _mcap_matrix import EXTRA_INPUTS, SUITE_INPUTS, Input, build, expected_messages, variants
from mcap.reader import NonSeekingReader

from cberb_ros.bags import BagReader
from cberb_ros.bags.mcap_survey import survey_mcap
from cberb_ros.bags.repair import repair_bag

Row = tuple[str, int, int, int, bytes]


def _cases() -> list[tuple[Input, str, frozenset[str]]]:
    out = []
    for inp in SUITE_INPUTS:
        out += [(inp, name, f) for name, f in variants(inp)]
    for k, inp in enumerate(EXTRA_INPUTS):
        every = 1 if k == 0 else 9  # the first in full, the others a spread of variants
        chosen = [v for v in variants(inp) if k == 0 or "ch" in v[1]]
        out += [(inp, name, f) for name, f in chosen[k % every :: every]]
    return out


CASES = _cases()


def _theirs(path: Path) -> list[Row]:
    # The non-seeking reader: mcap's seeking one needs the channels in the summary once
    # chunk indexes are there, which the specification does not ask for.
    with path.open("rb") as f:
        rows = [
            (c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, c, m in NonSeekingReader(f, validate_crcs=True).iter_messages()
        ]
    return sorted(rows, key=lambda r: r[1])


def _ours(path: Path) -> list[Row]:
    with BagReader(path) as reader:
        raw = reader.read_messages()
        assert not reader.damage and not reader.truncated
        assert reader.message_count == sum(len(r) for r in raw.values())
    rows: list[Row] = []
    for topic, r in raw.items():
        assert r.publish_time_ns is not None and r.sequence is not None
        for i in range(len(r)):
            t, p, s = int(r.log_time_ns[i]), int(r.publish_time_ns[i]), int(r.sequence[i])
            rows.append((topic, t, p, s, bytes(r.payloads[i])))
    return sorted(rows, key=lambda r: r[1])  # stable: each topic's ties keep their order


def test_the_matrix_is_the_suites() -> None:
    """The suite's 416 reader cases, by the suite's names."""
    names = [name for inp in SUITE_INPUTS for name, _ in variants(inp)]
    assert len(names) == len(set(names)) == 416
    assert "OneMessage-ch-chx-mx-pad-rch-rsh-st-sum" in names
    assert len(CASES) > 1000


@pytest.mark.parametrize(("inp", "name", "features"), CASES, ids=[c[1] for c in CASES])
def test_reads_surveys_and_repairs_as_the_spec_says(
    inp: Input, name: str, features: frozenset[str], tmp_path: Path
) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    path = bag / f"{name}.mcap"
    data = build(inp, features)
    path.write_bytes(data)
    want = expected_messages(inp)
    assert _theirs(path) == want
    assert _ours(path) == want
    survey = survey_mcap(path)
    assert survey.complete and not survey.damage, [str(d) for d in survey.damage]
    report = repair_bag(bag)
    assert report.rewritten_files == () and report.damaged_files == ()
    assert hashlib.sha256(path.read_bytes()).digest() == hashlib.sha256(data).digest()
    assert sorted(p.name for p in bag.iterdir()) == sorted([path.name, "metadata.yaml"])
    assert report.message_count == len(want)
    assert _ours(bag) == want  # and through the rebuilt metadata.yaml
    assert not repair_bag(bag).was_damaged


def test_two_files_of_the_matrix_read_as_one_bag(tmp_path: Path) -> None:
    """A directory of two matrix files (no metadata.yaml): all messages, then one bag."""
    inp = EXTRA_INPUTS[0]
    for name, features in (("a", frozenset({"ch", "mx", "chx", "st"})), ("b", frozenset())):
        (tmp_path / f"{name}.mcap").write_bytes(build(inp, features))
    twice = sorted(expected_messages(inp) * 2, key=lambda r: r[1])
    with BagReader(tmp_path) as reader:
        assert reader.metadata_problem
        assert reader.message_count == len(twice)
    report = repair_bag(tmp_path)
    assert report.rewritten_files == () and report.message_count == len(twice)
    assert sorted(r[1] for r in _ours(tmp_path)) == [r[1] for r in twice]
