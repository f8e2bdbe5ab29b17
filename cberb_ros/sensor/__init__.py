"""Measurement model of the CBERB FM gyroscope, free of ROS: noise, trackers, whirl, profiles.

Shared by the nodes, the bag tools and the offline simulator::

    from cberb_ros.model import mode_matched_point
    from cberb_ros.sensor import FmGyroSimulator, NoiseSettings
    sim = FmGyroSimulator(mode_matched_point(vdc_sense=5.0), NoiseSettings(), sample_rate_hz=200.0)
    block = sim.simulate([2.0] * 2000)      # or sim.step(2.0) one sample at a time
"""

from __future__ import annotations

from .diagnostics import (
    REGIMES,
    Diagnosis,
    DiagnosticLevel,
    OperatingPointSummary,
    diagnose,
    summarize,
)
from .estimation import VARIANCE_FLOOR_RAD2_S2, RateEstimator
from .measurement import FmGyroSimulator, Measurement, Sample
from .noise import IDEAL, NoiseSettings
from .operating import (
    CLAMP_FRACTION,
    NEAR_INSTABILITY_FRACTION,
    build_operating_point,
    instability_onset_rad_s,
    max_rate_rad_s,
)
from .profiles import PROFILE_KINDS, RateProfile

__all__ = [
    "CLAMP_FRACTION",
    "IDEAL",
    "NEAR_INSTABILITY_FRACTION",
    "PROFILE_KINDS",
    "REGIMES",
    "VARIANCE_FLOOR_RAD2_S2",
    "DiagnosticLevel",
    "Diagnosis",
    "FmGyroSimulator",
    "Measurement",
    "NoiseSettings",
    "OperatingPointSummary",
    "RateEstimator",
    "RateProfile",
    "Sample",
    "build_operating_point",
    "diagnose",
    "instability_onset_rad_s",
    "max_rate_rad_s",
    "summarize",
]
