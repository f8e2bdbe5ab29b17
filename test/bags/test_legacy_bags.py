"""Bags of layout 1 (before the physical error sources) replay with the figures they gave."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from _tolerance import FREQUENCY_RTOL, bag_rate_tolerance_rad_s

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


def _close(a: Any, b: Any, path: str, rate_tol: float) -> None:
    """Equal within what holds across machines (``_tolerance``).

    A rate (anything under errors, offline_vs_online or allan) within the bag's rate
    tolerance; a frequency within FREQUENCY_RTOL of the device's frequency scale (a split
    of 4e-12 Hz is one ulp of it); every other float to 1e-12 relative. ``identical`` is a
    promise of the environment that recorded the bag, so it is not compared here.
    """
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            if k != "identical":
                _close(a[k], b[k], f"{path}.{k}", rate_tol)
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]", rate_tol)
    elif isinstance(a, float) and isinstance(b, float):
        if path.split(".")[0] in ("errors", "offline_vs_online", "allan"):
            assert a == pytest.approx(b, rel=1e-12, abs=rate_tol), path
        elif path.endswith("_hz"):
            assert a == pytest.approx(b, rel=FREQUENCY_RTOL, abs=FREQUENCY_RTOL * 2e4), path
        else:
            assert a == pytest.approx(b, rel=1e-12, abs=1e-15), path
    else:
        assert a == b, path


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_layout_1_bags_replay_as_they_did(name: str) -> None:
    got = replay_bag(DATA / name).as_dict()
    ref = REFERENCE[name]
    rate_tol = bag_rate_tolerance_rad_s(DATA / name)
    for key in STABLE:
        _close(got[key], ref[key], key, rate_tol)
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
