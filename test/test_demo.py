"""`make demo`'s job, run as a user runs it: `cberb demo` through its console script."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cberb_ros.bags import read_bag
from cberb_ros.robot.baseline import cberb_rest_error_rad_s

pytestmark = pytest.mark.ros  # the live demo runs real nodes

CBERB = shutil.which("cberb") or str(Path(sys.executable).with_name("cberb"))


def test_demo_runs_live_nodes_records_and_compares(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            CBERB,
            "demo",
            "--out",
            str(tmp_path),
            "--duration",
            "2.5",
            "--ahrs-duration",
            "3",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=180,
        env=os.environ.copy(),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    out = json.loads(proc.stdout)
    assert len(out["reproduction"]) >= 8
    assert all(Path(f).exists() for f in out["figures"])
    live = out["live"]
    # The bag really holds all five gyro topics, read back by the bag layer.
    topics = read_bag(live["bag"])
    for topic in ("/spin_rate_cmd", "/modal_frequencies", "/imu/data_raw", "/rate_estimate"):
        assert topic in topics and len(topics[topic].payloads) >= 100, topic
    assert "/diagnostics" in topics
    # The offline inversion is the online estimator's code path: identical results.
    agree = live["offline_vs_online"]["/rate_estimate"]
    assert agree["identical"] is True, live["offline_vs_online"]
    assert agree["matched"] >= agree["messages"] - 5, agree  # the recorder joined at once
    # A 2 rad/s sine, mode matched, noise on: errors are small against the command.
    errors = live["errors"]["online"]
    assert errors["rms_rad_s"] < 0.1
    assert abs(errors["scale_factor_error"]) < 0.02
    assert Path(live["plot"]).stat().st_size > 10_000
    # The robot-stack consumer: each chain's filter ran on real messages, errors bounded.
    ahrs = out["ahrs"]
    assert ahrs["duration_s"] == 3.0
    for name in ("gaussian", "ideal"):
        chain = ahrs["chains"][name]
        assert chain["available"] is True, chain
        assert chain["counts"]["published"] >= 0.9 * 3.0 * ahrs["rate_hz"]
        assert chain["summary"]["attitude_rms_rad"] < 0.1  # 6 deg: gross errors only
    # The CBERB chain ran too, its mode-matching loop on (the installed config's): at rest
    # the loop closes most of the split gravity reopens across the x gyro's drive axis
    # (without it, the budget's dead band: 1.7 rad/s; test_robot_nodes checks that side).
    cberb = ahrs["chains"]["cberb"]
    assert cberb["available"] is True, cberb
    assert cberb["gyro"]["settings"]["mode_match_tracking"] is True
    untracked = cberb_rest_error_rad_s([0.0, 0.0, 9.80665], {"mode_match_tracking": False})
    rest = cberb["gyro_error"]["static_mean_rad_s"][0]
    assert abs(rest) < 0.25 * untracked[0]
    assert math.isfinite(cberb["summary"]["attitude_rms_rad"])
    assert Path(ahrs["plot"]).stat().st_size > 10_000
