"""The robot chains' gyro is the installed parameter file's: the same mode-matching loop."""

from __future__ import annotations

from pathlib import Path

import yaml

from cberb_ros.nodes.robot_chain import PRODUCT_GYRO

CONFIG = Path(__file__).resolve().parents[2] / "config" / "gyro_sim.yaml"


def test_product_gyro_is_the_config_file_s() -> None:
    params = yaml.safe_load(CONFIG.read_text())["/**/gyro_sim"]["ros__parameters"]
    for name, value in PRODUCT_GYRO.items():
        assert params[name] == value, name
