"""Operating point from the user's bias settings (optionally mode-matched) and its limits."""

from __future__ import annotations

import math
from functools import lru_cache

from ..model.gyroscopic import instability_region
from ..model.inversion import mode_matched_point
from ..model.parameters import DeviceParameters, check_finite
from ..model.reduced import OperatingPoint

__all__ = [
    "CLAMP_FRACTION",
    "NEAR_INSTABILITY_FRACTION",
    "build_operating_point",
    "instability_onset_rad_s",
    "max_rate_rad_s",
]

# Commands are clamped just inside the first instability region: there the lower mode's
# frequency has already fallen to a few per cent of its rest value.
CLAMP_FRACTION = 0.99
# Diagnostics call a rate "near instability" from this fraction of the onset on.
NEAR_INSTABILITY_FRACTION = 0.8


@lru_cache(maxsize=64)
def build_operating_point(
    device: DeviceParameters,
    *,
    vdc_drive: float,
    vdc_sense: float,
    mode_match: bool,
    quality_factor: float = math.inf,
) -> OperatingPoint:
    """The operating point of ``device`` at these biases; cached (the matching takes ~10 ms).

    With ``mode_match`` the drive bias is chosen so that the drive frequency equals the sense
    frequency at ``vdc_sense``, and ``vdc_drive`` is ignored.

    Raises:
        PullInError: a bias at or beyond pull-in (the message says "pull-in").
        ParameterError: a NaN, infinite or negative bias, or a sense bias no drive bias matches.
    """
    vs = check_finite("vdc_sense", vdc_sense, unit="V", non_negative=True)
    vd = check_finite("vdc_drive", vdc_drive, unit="V", non_negative=True)
    if mode_match:
        return mode_matched_point(device, vdc_sense=vs, quality_factor=quality_factor)
    return OperatingPoint(device, vd, vs, quality_factor=quality_factor)


@lru_cache(maxsize=64)
def instability_onset_rad_s(op: OperatingPoint) -> float:
    """Lowest |rate| (rad/s) at which a branch of the model loses stability (inf if none)."""
    region = instability_region(op)
    return float(region[0][0]) if region else math.inf


def max_rate_rad_s(op: OperatingPoint) -> float:
    """Largest |rate| (rad/s) the measurement model accepts; larger commands are clamped."""
    return CLAMP_FRACTION * instability_onset_rad_s(op)
