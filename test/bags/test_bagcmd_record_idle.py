"""`cberb record --duration S` with nothing publishing ends after S s with an empty, valid bag."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from _rosutil import child_env, private_domain, script

from cberb_ros.bags.reader import BagReader

pytestmark = pytest.mark.ros


def test_record_with_nothing_publishing_ends_after_the_duration(tmp_path: Path) -> None:
    bag = tmp_path / "idle"
    topic = f"/cberb_idle_{os.getpid()}"
    t0 = time.monotonic()
    run = subprocess.run(
        [script("cberb"), "record", str(bag), "--duration", "2", "--topics", topic, "--json"],
        env=child_env(private_domain(61)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    elapsed = time.monotonic() - t0
    assert run.returncode == 0, run.stderr
    assert elapsed >= 2.0, elapsed
    summary = json.loads(run.stdout)
    assert summary["message_count"] == 0 and summary["stopped_by"] == "duration", summary
    assert f"no message on {topic} within 2 s; the bag is empty" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
    with BagReader(bag) as reader:
        assert reader.message_count == 0
        assert not reader.truncated and not reader.damage


def test_wait_bounds_the_wait_for_a_first_message(tmp_path: Path) -> None:
    """``--wait`` replaces the duration as the wait for a first message (the demo's 60 s)."""
    argv = [script("cberb"), "record", str(tmp_path / "b"), "--duration", "120", "--wait", "1"]
    t0 = time.monotonic()
    run = subprocess.run(
        [*argv, "--topics", f"/cberb_idle_{os.getpid()}", "--quiet"],
        env=child_env(private_domain(61)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert time.monotonic() - t0 < 60
    assert "within 1 s; the bag is empty" in run.stderr, run.stderr
