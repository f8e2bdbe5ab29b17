"""Every sample bag in bags/: replayed, re-simulated from its own seed, read independently.

The committed bags were written on one machine and are checked on any (``_tolerance``):
the offline inversion reproduces every recorded online estimate within the rate tolerance
(bit for bit on the machine that wrote them), the comparison metrics stay inside the
bounds stated here (and in bags/README.md), re-running the model with the seed and
configuration stored in the bag gives the recorded frequencies within 1e-13 relative and
the same whirl signs, and ``mcap`` with ``mcap-ros2-support``'s DecoderFactory reads the
same messages as ``rosbags``. Bit for bit holds within one environment: a bag that
``cberb simulate`` writes here replays identical and re-simulates byte for byte.
"""

from __future__ import annotations

import dataclasses
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _resimulate import resimulate, resimulate_recording
from _tolerance import FREQUENCY_RTOL, bag_rate_tolerance_rad_s
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from numpy.testing import assert_allclose
from rosbags.rosbag2 import Reader

from cberb_ros.bags import BagReader, decode_vector3_stamped
from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.config import KEY_COMMAND, GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.interfaces import (
    DIAGNOSTICS,
    MODAL_FREQUENCIES,
    RECORDED_TOPICS,
    SPIN_RATE_APPLIED,
    SPIN_RATE_CMD,
)

BAGS = Path(__file__).resolve().parents[2] / "bags"
CBERB = shutil.which("cberb") or str(Path(sys.executable).with_name("cberb"))
SAMPLE_BAGS = sorted(p for p in BAGS.iterdir() if (p / "metadata.yaml").exists())

# Bounds on the offline estimate's error against the commanded rate (rad/s; the scale-factor
# error is dimensionless). Mode-matched sine, 2 rad/s at 1 Hz, 100 Hz samples: noise about
# 4 mrad/s plus the tracker lag. Mismatched step 10 -> 30 rad/s: a larger noise gain, and
# the first sample after each step is still on its way (tracker lag). Live sine: the
# profile's start is fitted, so the lag is absorbed.
BOUNDS = {
    "sine_mode_matched": {"rms": 0.01, "bias": 0.003, "max": 0.03, "scale": 0.005},
    "step_mismatched": {"rms": 0.3, "bias": 0.05, "max": 2.0, "scale": 0.01},
    "live_sine": {"rms": 0.01, "bias": 0.003, "max": 0.03, "scale": 0.005},
}


def test_the_sample_bags_are_there_and_small() -> None:
    names = {p.name for p in SAMPLE_BAGS}
    assert {"sine_mode_matched", "step_mismatched"} <= names
    assert names <= set(BOUNDS), "every sample bag has stated bounds"
    readme = (BAGS / "README.md").read_text()
    for bag in SAMPLE_BAGS:
        size = sum(f.stat().st_size for f in bag.iterdir())
        assert size < 500_000, (bag.name, size)
        with BagReader(bag) as reader:
            counts = {t: i.message_count for t, i in reader.topics.items()}
            custom = reader.read_custom_data()
        config = GyroConfig.from_custom_data(custom)
        if config.source == "simulate":
            # step_mismatched predates /spin_rate_applied (replay then compares with the
            # command); every other recorded topic is there.
            assert set(RECORDED_TOPICS) - {SPIN_RATE_APPLIED} <= set(counts) <= set(RECORDED_TOPICS)
            assert all(n >= 100 for t, n in counts.items() if t != DIAGNOSTICS)
            assert counts[DIAGNOSTICS] >= 1  # 1 Hz
            assert custom[KEY_COMMAND] in readme.replace("\\\n", "").replace("\n  ", " ")
        else:
            assert all(n >= 100 for t, n in counts.items() if t != DIAGNOSTICS)
        assert bag.name in readme


@pytest.mark.parametrize("bag", SAMPLE_BAGS, ids=lambda p: p.name)
def test_replay_reproduces_the_online_estimate_and_stays_in_bounds(bag: Path) -> None:
    result = replay_bag(bag)
    assert not result.truncated
    agree = result.metrics["offline_vs_online"]
    assert set(agree) == {"/rate_estimate", "/imu/data_raw"}
    tolerance = bag_rate_tolerance_rad_s(bag)
    for topic, a in agree.items():
        assert a["messages"] >= 100 and a["unmatched"] == 0, topic
        assert a["max_abs_diff_rad_s"] <= tolerance, (topic, a, tolerance)
    bounds = BOUNDS[bag.name]
    for which in ("offline", "online"):
        e = result.metrics["errors"][which]
        assert e["rms_rad_s"] < bounds["rms"], (which, e)
        assert abs(e["bias_rad_s"]) < bounds["bias"], (which, e)
        assert e["max_abs_error_rad_s"] < bounds["max"], (which, e)
        assert abs(e["scale_factor_error"]) < bounds["scale"], (which, e)
    assert result.metrics["allan"] is not None


@pytest.mark.parametrize("bag", SAMPLE_BAGS, ids=lambda p: p.name)
def test_resimulating_with_the_recorded_seed_gives_the_recorded_frequencies(bag: Path) -> None:
    with BagReader(bag) as reader:
        config = GyroConfig.from_custom_data(reader.read_custom_data())
        raw = reader.read_messages(
            [t for t in (SPIN_RATE_CMD, MODAL_FREQUENCIES) if t in reader.topics]
        )
    freqs = decode_vector3_stamped(raw[MODAL_FREQUENCIES].payloads).xyz
    if config.source == "simulate":
        cmd = decode_vector3_stamped(raw[SPIN_RATE_CMD].payloads).xyz[:, config.axis_index]
        m = resimulate(config, cmd)
        lo, hi, whirl = m.lower_hz, m.upper_hz, m.whirl
    else:  # a live recording starts mid-stream: locate it in the node's stream
        stamps = decode_vector3_stamped(raw[MODAL_FREQUENCIES].payloads).stamp_ns
        index, m = resimulate_recording(config, stamps, freqs[:, 0], rtol=FREQUENCY_RTOL)
        lo, hi, whirl = m.lower_hz[index], m.upper_hz[index], m.whirl[index]
    assert_allclose(lo, freqs[:, 0], rtol=FREQUENCY_RTOL, atol=0)
    assert_allclose(hi, freqs[:, 1], rtol=FREQUENCY_RTOL, atol=0)
    # The split is what the rate is read from: within the same tolerance of the frequency.
    assert_allclose(hi - lo, freqs[:, 1] - freqs[:, 0], rtol=0, atol=FREQUENCY_RTOL * hi.max())
    assert np.array_equal(whirl, freqs[:, 2])


def test_a_bag_simulated_here_is_bit_for_bit(tmp_path: Path) -> None:
    """In one environment: the recorded command re-simulated, replayed and re-run match exactly."""
    bag = BAGS / "step_mismatched"
    with BagReader(bag) as reader:
        custom = reader.read_custom_data()
    argv = shlex.split(custom[KEY_COMMAND])
    out = tmp_path / "again"
    argv[argv.index("--output") + 1] = str(out)
    proc = subprocess.run(
        [CBERB, *argv[1:], "--quiet"], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr
    result = replay_bag(out)
    for topic, a in result.metrics["offline_vs_online"].items():
        assert a["identical"] and a["max_abs_diff_rad_s"] == 0.0, (topic, a)
    with BagReader(out) as reader:
        config = GyroConfig.from_custom_data(reader.read_custom_data())
        raw = reader.read_messages([SPIN_RATE_CMD, MODAL_FREQUENCIES])
    freqs = decode_vector3_stamped(raw[MODAL_FREQUENCIES].payloads).xyz
    cmd = decode_vector3_stamped(raw[SPIN_RATE_CMD].payloads).xyz[:, config.axis_index]
    m = resimulate(config, cmd)
    assert m.lower_hz.tobytes() == freqs[:, 0].tobytes()
    assert m.upper_hz.tobytes() == freqs[:, 1].tobytes()
    assert np.array_equal(m.whirl, freqs[:, 2])


def _plain(value: Any) -> Any:
    """A message as nested builtins, whichever library decoded it."""
    if isinstance(value, (bool, int, float, str, bytes)) or value is None:
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if dataclasses.is_dataclass(value):
        names = [f.name for f in dataclasses.fields(value)]
    else:
        names = list(type(value).__slots__)
    # mcap_ros2 lists constants (OK, WARN...) among the slots; rosbags does not.
    return {n: _plain(getattr(value, n)) for n in names if not (n.startswith("_") or n.isupper())}


@pytest.mark.parametrize("bag", SAMPLE_BAGS, ids=lambda p: p.name)
def test_mcap_ros2_and_rosbags_read_the_same_messages(bag: Path) -> None:
    store = typestore()
    with Reader(bag) as reader:
        ours = [
            (c.topic, t, bytes(d), _plain(store.deserialize_cdr(d, c.msgtype)))
            for c, t, d in reader.messages()
        ]
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        theirs = [
            (ch.topic, msg.log_time, bytes(msg.data), _plain(decoded))
            for _schema, ch, msg, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(log_time_order=True)
        ]

    def key(row: tuple) -> tuple:
        return row[0], row[1], row[2]

    ours.sort(key=key)
    theirs.sort(key=key)
    assert len(ours) == len(theirs) == BagReader(bag).message_count
    for a, b in zip(ours, theirs, strict=True):
        assert a[:3] == b[:3]
        assert a[3] == b[3], a[0]
