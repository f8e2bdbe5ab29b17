"""What holds across machines: a committed bag re-simulates and replays within tolerances.

LAPACK, BLAS and numpy's SIMD loops give results that differ in their last bits from one
CPU or kernel to another. Within one environment the model, ``cberb simulate`` and the
nodes are bit for bit; across environments the tests assert (docs/testing.md):

- frequencies within ``FREQUENCY_RTOL`` relative (1e-13, 450 ulp; bags written on another x86-64
  CPU re-simulate here within 1.5e-15);
- each estimate within ``rate_tolerance_rad_s`` of its pair at that relative tolerance:
  the noise gain at the pair's rate (the whole estimate near zero rate of a mismatched
  device, where the estimate goes as the square root of the split).

Tests import this module as ``_tolerance`` (test/bags/conftest.py puts this directory on
``sys.path``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cberb_ros.bags import BagReader, decode_vector3_stamped
from cberb_ros.bags.config import GyroConfig
from cberb_ros.interfaces import MODAL_FREQUENCIES
from cberb_ros.model import rate_tolerance_rad_s

FREQUENCY_RTOL = 1e-13


def bag_rate_tolerance_rad_s(bag: Path) -> float:
    """The largest rate tolerance over a one-axis bag's recorded frequency pairs, rad/s."""
    with BagReader(bag) as reader:
        config = GyroConfig.from_custom_data(reader.read_custom_data())
        raw = reader.read_messages([MODAL_FREQUENCIES])[MODAL_FREQUENCIES]
    xyz = decode_vector3_stamped(raw.payloads).xyz
    tol = rate_tolerance_rad_s(
        config.operating_point(), xyz[:, 0], xyz[:, 1], xyz[:, 2], rtol=FREQUENCY_RTOL
    )
    return float(np.max(tol))
