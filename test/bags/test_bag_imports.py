"""The bag layer is ROS-free: importing it must not import rclpy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cberb_ros


def test_importing_bags_does_not_import_rclpy() -> None:
    root = Path(cberb_ros.__file__).resolve().parent.parent
    code = (
        "import sys, cberb_ros.bags, cberb_ros.bags.repair, cberb_ros.bags.reader;"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in {'rclpy', 'rosidl_runtime_py'});"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


def test_no_ros_import_in_the_source() -> None:
    src = Path(cberb_ros.__file__).resolve().parent / "bags"
    for path in src.glob("*.py"):
        text = path.read_text()
        assert "import rclpy" not in text and "from rclpy" not in text, path
