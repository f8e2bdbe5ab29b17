"""The physics core imports numpy and scipy only: never rclpy (or any ROS package)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

_CHECK = """
import sys
import cberb_ros.model as m
from cberb_ros.model import OperatingPoint, coupled_frequencies, invert_rate
op = OperatingPoint()
sw = coupled_frequencies(op, [0.0, 1.0])
invert_rate(op, sw.lower_hz, sw.upper_hz)
ros = sorted(n for n in sys.modules if n.split('.')[0] in
             {'rclpy', 'rcl_interfaces', 'sensor_msgs', 'std_msgs', 'geometry_msgs', 'rosbags'})
print(','.join(ros))
"""


def _run(env_extra: dict[str, str]) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [*env_extra.pop("PREPEND", "").split(os.pathsep), str(REPO), env.get("PYTHONPATH", "")]
    ).strip(os.pathsep)
    env.update(env_extra)
    return subprocess.run(
        [sys.executable, "-c", _CHECK],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        cwd=REPO,
    )


def test_model_import_does_not_load_ros() -> None:
    proc = _run({})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


def test_model_import_survives_a_poisoned_rclpy(tmp_path: Path) -> None:
    """An rclpy that raises on import: the core still imports and runs."""
    fake = tmp_path / "rclpy"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('the physics core imported rclpy')\n")
    proc = _run({"PREPEND": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
    # The poison works: importing rclpy in the same environment fails.
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    bad = subprocess.run(
        [sys.executable, "-c", "import rclpy"], capture_output=True, text=True, env=env, timeout=60
    )
    assert bad.returncode != 0 and "physics core imported rclpy" in bad.stderr
