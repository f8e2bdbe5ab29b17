"""Bags of layout 1 (before the physical error sources) replay with the figures they gave."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.reader import BagReader
from cberb_ros.bags.replay import replay_bag

DATA = Path(__file__).resolve().parents[1] / "data" / "bags_v1"
REFERENCE = json.loads((DATA / "replay_reference.json").read_text())
# What replay reports of a bag's content and its scores; timings, paths and the count of
# messages read (which depends on what replay reads, not on the bag) are left out.
STABLE = (
    "errors",
    "offline_vs_online",
    "samples",
    "valid_samples",
    "duration_s",
    "operating_point",
    "command_source",
    "command_clamped_samples",
    "topics",
    "truncated",
)


def _close(a: Any, b: Any, path: str) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15), path
    else:
        assert a == b, path


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_layout_1_bags_replay_as_they_did(name: str) -> None:
    got = replay_bag(DATA / name).as_dict()
    ref = REFERENCE[name]
    for key in STABLE:
        _close(got[key], ref[key], key)
    assert got["allan"]["tau_s"] == ref["allan"]["tau_s"]
    assert got["allan"]["adev_rad_s"] == pytest.approx(ref["allan"]["adev_rad_s"], rel=1e-9)


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_layout_1_reads_back_with_its_sources_off(name: str) -> None:
    custom = BagReader(DATA / name).read_custom_data()
    assert custom["cberb_ros.format"] == "1"
    config = GyroConfig.from_custom_data(custom)
    # Parameters the bag does not carry had no effect then: they read back as off.
    assert not config.noise.thermomechanical_noise
    assert config.noise.bias_noise_v_per_sqrt_hz == 0.0
    assert config.noise.bias_flicker_v == 0.0
    assert config.noise.bias_drift_v_per_sqrt_s == 0.0
    assert config.temperature.temperature_k == config.thermal.reference_temperature_k
