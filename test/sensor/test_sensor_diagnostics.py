"""Diagnostics content: regimes, levels, keys."""

from __future__ import annotations

import math

import pytest

from cberb_ros.model import DeviceParameters, OperatingPoint, PullInError, mode_matched_point
from cberb_ros.sensor import (
    IDEAL,
    REGIMES,
    DiagnosticLevel,
    NoiseSettings,
    build_operating_point,
    diagnose,
    summarize,
)

KEYS = {
    "regime",
    "rate_rad_s",
    "vdc_drive_v",
    "vdc_sense_v",
    "lower_hz",
    "upper_hz",
    "split_hz",
    "sensitivity_hz_per_rad_s",
    "pull_in_margin_drive",
    "pull_in_margin_sense",
    "rate_stddev_rad_s",
    "instability_onset_rad_s",
}


def test_matched_is_ok_with_pi_slope() -> None:
    d = diagnose(mode_matched_point(vdc_sense=5.0), 2.0, noise=NoiseSettings(), mode_match=True)
    v = d.as_dict()
    assert d.level is DiagnosticLevel.OK and d.regime == "matched"
    assert set(v) >= KEYS
    assert float(v["sensitivity_hz_per_rad_s"]) == pytest.approx(1 / math.pi, rel=0.02)
    assert float(v["rate_stddev_rad_s"]) > 0 and v["mode_match"] == "true"
    assert all(isinstance(k, str) and isinstance(x, str) for k, x in d.values)


def test_paper_bias_is_mismatched_quadratic_warn() -> None:
    op = OperatingPoint(DeviceParameters(), 0.0, 0.0)
    d = diagnose(op, 0.5, noise=IDEAL)
    assert d.regime == "mismatched-quadratic" and d.level is DiagnosticLevel.WARN
    assert float(d.as_dict()["sensitivity_ratio"]) < 0.01
    assert float(d.as_dict()["zero_rate_split_hz"]) > 100.0
    # At high rates the Coriolis split dominates: linear, though still mismatched.
    assert diagnose(op, 2000.0, noise=IDEAL).regime == "mismatched-linear"


def test_near_instability_and_clamp() -> None:
    op = mode_matched_point(vdc_sense=5.0)
    s = summarize(op)
    d = diagnose(op, 0.9 * s.instability_onset_rad_s, noise=IDEAL)
    assert d.regime == "near instability" and d.level is DiagnosticLevel.WARN
    d = diagnose(op, s.max_rate_rad_s, noise=NoiseSettings(), clamped=True)
    assert d.level is DiagnosticLevel.ERROR and "clamped" in d.message
    assert all(math.isfinite(float(x)) for k, x in d.values if k.endswith(("_hz", "_rad_s")))


def test_counters_and_pull_in_margin_warn() -> None:
    op = mode_matched_point(vdc_sense=5.0)
    d = diagnose(op, 1.0, noise=IDEAL, dropped_commands=3)
    assert d.level is DiagnosticLevel.WARN and "3 non-finite" in d.message
    near = build_operating_point(
        DeviceParameters(), vdc_drive=34.0, vdc_sense=1.0, mode_match=False
    )
    d = diagnose(near, 1.0, noise=IDEAL)
    assert d.level is DiagnosticLevel.WARN and "pull-in" in d.message
    assert set(REGIMES) >= {"matched", "mismatched-quadratic", "near instability"}


def test_build_operating_point_refuses_pull_in() -> None:
    with pytest.raises(PullInError, match="pull-in"):
        build_operating_point(DeviceParameters(), vdc_drive=1.0, vdc_sense=40.0, mode_match=True)
    with pytest.raises(ValueError, match="negative"):
        build_operating_point(DeviceParameters(), vdc_drive=-1.0, vdc_sense=1.0, mode_match=False)
    op = build_operating_point(DeviceParameters(), vdc_drive=99.0, vdc_sense=5.0, mode_match=True)
    assert op.vdc_drive == pytest.approx(12.21, abs=0.01)
