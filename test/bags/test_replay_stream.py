"""A streamed replay (many small blocks) gives the numbers of the whole-bag path.

The accumulators are held against the array functions they replace, on the same data split
at random places; the streamed replay of a bag read in many chunks against the same bag
read as one block, and against the array functions on its full series.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import allantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cberb_ros.bags import BagReader, BagWriter
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.replay import replay_bag
from cberb_ros.bags.replay_metrics import (
    DelayAccumulator,
    ErrorAccumulator,
    LagAccumulator,
    PeriodAccumulator,
    error_stats,
    latency_stats,
    tracking_lag_s,
)
from cberb_ros.bags.simulate import simulate_bag
from cberb_ros.sensor import RateProfile
from cberb_ros.sensor.allan import AllanAccumulator


def _splits(n: int, cuts: list[int]) -> list[slice]:
    edges = sorted({0, n, *(c % (n + 1) for c in cuts)})
    return [slice(a, b) for a, b in itertools.pairwise(edges)]


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(0, 5000), max_size=12), seed=st.integers(0, 2**31))
def test_accumulators_equal_the_array_functions(cuts: list[int], seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n) / 1000.0
    ref = 2.0 * np.sin(2 * np.pi * t) + 0.5
    est = 1.01 * np.roll(ref, 3) + 0.003 + rng.normal(0, 0.01, n)
    est[rng.integers(0, n, 20)] = np.nan
    delays = rng.integers(0, 3_000_000, n)
    stamps = 1_700_000_000 * 10**9 + np.cumsum(rng.choice([999_000, 1_000_000, 1_001_000], n))
    err, lag, dly, per = (
        ErrorAccumulator(),
        LagAccumulator(2000),
        DelayAccumulator(8),
        PeriodAccumulator(),
    )
    allan = AllanAccumulator(8)
    for s in _splits(n, cuts):
        err.add(est[s], ref[s])
        lag.add(ref[s], est[s])
        dly.add(delays[s])
        per.add(stamps[s])
        allan.add(est[s] - ref[s])
    whole = error_stats(est, ref)
    got = err.result()
    assert got["n"] == whole["n"]
    for key in (
        "rms_rad_s",
        "bias_rad_s",
        "std_rad_s",
        "max_abs_error_rad_s",
        "scale_factor_error",
    ):
        assert got[key] == pytest.approx(whole[key], rel=1e-9, abs=1e-15), key
    assert lag.result(1e-3) == pytest.approx(tracking_lag_s(ref, est, 1e-3), rel=1e-9)
    assert dly.result() == latency_stats(delays)
    assert per.median_ns() == np.median(np.diff(stamps))
    e = (est - ref)[np.isfinite(est - ref)]
    taus, adev, _, count = allantools.oadev(e, rate=1000.0, data_type="freq", taus="octave")
    curve = allan.curve(1000.0)
    assert curve is not None
    np.testing.assert_allclose(curve.tau_s, taus, rtol=0)
    np.testing.assert_allclose(curve.adev, adev, rtol=1e-9)
    np.testing.assert_array_equal(curve.count, count)


def test_constant_command_and_long_delays() -> None:
    ref = np.full(100, 2.0)
    est = np.full(100, 2.2)
    err = ErrorAccumulator()
    err.add(est[:30], ref[:30])
    err.add(est[30:], ref[30:])
    assert err.result()["scale_factor_error"] == pytest.approx(
        error_stats(est, ref)["scale_factor_error"]
    )
    lag = LagAccumulator(10)
    lag.add(ref, est)
    assert lag.result(1e-3) is None  # a command that does not vary has no lag
    d = DelayAccumulator(4)
    d.add(np.array([1, 2, 3]))
    d.add(np.array([5 * 10**9]))  # beyond int32: the store widens
    assert d.result() == latency_stats(np.array([1, 2, 3, 5 * 10**9]))


def _numbers(metrics: Any, prefix: str = "") -> dict[str, Any]:
    """Every scalar of a nested metrics dict, by dotted key."""
    out: dict[str, Any] = {}
    if isinstance(metrics, dict):
        for k, v in metrics.items():
            out.update(_numbers(v, f"{prefix}{k}."))
    elif isinstance(metrics, list):
        for i, v in enumerate(metrics):
            out.update(_numbers(v, f"{prefix}{i}."))
    else:
        out[prefix.rstrip(".")] = metrics
    return out


def _same(a: dict[str, Any], b: dict[str, Any]) -> None:
    na, nb = _numbers(a), _numbers(b)
    assert set(na) == set(nb)
    for key, va in na.items():
        vb = nb[key]
        if isinstance(va, float) and isinstance(vb, float):
            assert va == pytest.approx(vb, rel=1e-9, abs=1e-14), key
        else:
            assert va == vb, key


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("stream")
    sine = root / "sine"
    config = GyroConfig(profile=RateProfile("sine", 2.0, 1.0), publish_rate=1000.0, seed=3)
    simulate_bag(sine, config, duration_s=30.0, chunk_size_bytes=16 * 1024)
    # A live recording: no command topic, the profile's start fitted, latencies not zero.
    live = root / "live"
    reader = BagReader(sine)
    raw = reader.read_messages(["/modal_frequencies", "/rate_estimate", "/imu/data_raw"])
    rng = np.random.default_rng(1)
    with BagWriter(live, chunk_size_bytes=16 * 1024) as bag:
        for key, value in reader.read_custom_data().items():
            bag.set_custom_data(key, value)
        bag.set_custom_data("cberb_ros.source", "record")
        logs = {}
        for topic, r in raw.items():
            bag.add_topic(topic, r.msgtype)
            late = rng.integers(0, 2_000_000, len(r)) if topic != "/modal_frequencies" else 0
            logs[topic] = r.log_time_ns + late  # receipt after the stamp, as a recorder logs
        # In turns of 500 samples per topic, as messages of a live system interleave.
        for k in range(517, len(raw["/modal_frequencies"]), 500):
            for topic, r in raw.items():
                bag.write_many(topic, logs[topic][k : k + 500], r.payloads[k : k + 500])
    return {"sine": sine, "live": live}


@pytest.mark.parametrize("name", ["sine", "live"])
def test_streamed_replay_equals_the_whole_bag_path(name: str, bags: dict[str, Path]) -> None:
    streamed = replay_bag(bags[name], block_samples=1000)
    whole = replay_bag(bags[name], block_samples=None)
    # The topics are written in turns (4096 samples in simulate, 500 here): a block a turn.
    assert streamed.blocks >= 29_000 // 4096 and whole.blocks == 1
    assert streamed.steps_read > 100, "read chunk by chunk"
    a, b = streamed.as_dict(), whole.as_dict()
    for key in ("elapsed_s", "messages_per_s"):
        a.pop(key), b.pop(key)
    _same(a, b)
    if name == "live":
        assert a["command_source"].startswith("profile sine")
        assert a["latency"]["online_log_minus_stamp"]["max_s"] > 0
    assert {"tau_s", "adev_rad_s", "count", "grade"} <= set(a["allan"])


def test_streamed_replay_equals_the_array_functions(bags: dict[str, Path]) -> None:
    """On the full series the result keeps, the functions that take whole arrays agree."""
    r = replay_bag(bags["sine"], block_samples=777, keep_series=True)
    assert r.offline is not None and r.command is not None and r.valid is not None
    assert r.offline.stamp_ns.size == r.samples == 30_000
    whole = error_stats(r.offline.rate_rad_s, r.command)
    _same(r.metrics["errors"]["offline"], whole)
    lag = tracking_lag_s(r.command, r.offline.rate_rad_s, 1e-3)
    assert r.metrics["latency"]["tracking_lag_s"] == pytest.approx(lag, rel=1e-9)
    e = r.offline.rate_rad_s - r.command
    taus, adev, _, _ = allantools.oadev(
        e[np.isfinite(e)], rate=1000.0, data_type="freq", taus="octave"
    )
    np.testing.assert_allclose(r.metrics["allan"]["adev_rad_s"], adev, rtol=1e-9)
    np.testing.assert_allclose(r.metrics["allan"]["tau_s"], taus, rtol=0)
    online = r.online["/rate_estimate"]
    assert np.array_equal(online.rate_rad_s, r.offline.rate_rad_s)


@pytest.mark.parametrize("block_samples", [None, 300])
def test_estimates_before_the_first_recorded_pair_do_not_break_identity(
    bags: dict[str, Path], tmp_path: Path, block_samples: int | None
) -> None:
    """A recorder that joins a running system may get an estimate whose frequency pair went
    by before its own subscription matched: such estimates are counted (``before_record``)
    and left out of ``identical``; a pair lost inside the record still breaks it."""
    reader = BagReader(bags["sine"])
    raw = reader.read_messages(["/modal_frequencies", "/rate_estimate", "/imu/data_raw"])
    n = 2000

    def write(path: Path, skip: set[int]) -> Path:
        with BagWriter(path, chunk_size_bytes=16 * 1024) as bag:
            for key, value in reader.read_custom_data().items():
                bag.set_custom_data(key, value)
            for topic, r in raw.items():
                bag.add_topic(topic, r.msgtype)
                keep = [k for k in range(n) if not (topic == "/modal_frequencies" and k in skip)]
                bag.write_many(topic, r.log_time_ns[keep], [r.payloads[k] for k in keep])
        return path

    late = replay_bag(write(tmp_path / "late", {0, 1, 2}), block_samples=block_samples)
    for topic, agree in late.as_dict()["offline_vs_online"].items():
        assert agree["before_record"] == 3, topic
        assert agree["unmatched"] == 3 and agree["identical"] is True, (topic, agree)
    gap = replay_bag(write(tmp_path / "gap", {0, 1, 2, 1000}), block_samples=block_samples)
    for topic, agree in gap.as_dict()["offline_vs_online"].items():
        assert agree["before_record"] == 3 and agree["unmatched"] == 4, (topic, agree)
        assert agree["identical"] is False, topic
