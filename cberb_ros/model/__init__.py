"""Physics core of the CBERB gyroscope: numpy and scipy only, no ROS.

Typical use::

    from cberb_ros.model import DeviceParameters, OperatingPoint, coupled_frequencies, invert_rate
    op = OperatingPoint(DeviceParameters(), vdc_drive=10.0, vdc_sense=5.0)
    sweep = coupled_frequencies(op, [0.0, 1.0, 2.0])
    rate = invert_rate(op, sweep.lower_hz, sweep.upper_hz, whirl_sign(op, [0.0, 1.0, 2.0]))
"""

from __future__ import annotations

from .acceleration import LoadedPoint, loaded_point, rate_error_rad_s
from .errors import CberbError, InstabilityError, InversionError, ParameterError, PullInError
from .gyroscopic import (
    FrequencySweep,
    all_coupled_frequencies_hz,
    check_stable,
    coupled_frequencies,
    damped_eigenvalues,
    instability_region,
    split_slope_hz_per_rad_s,
    stable_mask,
    whirl_sign,
    whirl_sign_from_eigenvectors,
)
from .inversion import (
    invert_rate,
    invert_rate_scalar,
    invert_rate_unchecked,
    match_drive_voltage,
    match_sense_voltage,
    mode_matched_point,
    rate_noise_gain_rad_s_per_hz,
    rate_tolerance_rad_s,
)
from .modes import MAX_MODES, Direction, ModeSet, exact_modes, natural_frequencies_hz
from .parameters import PARAMETER_UNITS, DeviceParameters, check_finite, parse_overrides
from .reduced import CharacteristicCoefficients, OperatingPoint, exact_pull_in_voltage
from .statics import exact_compliance, pull_in_voltage, static_deflection

__all__ = [
    "MAX_MODES",
    "PARAMETER_UNITS",
    "CberbError",
    "CharacteristicCoefficients",
    "DeviceParameters",
    "Direction",
    "FrequencySweep",
    "InstabilityError",
    "InversionError",
    "LoadedPoint",
    "ModeSet",
    "OperatingPoint",
    "ParameterError",
    "PullInError",
    "all_coupled_frequencies_hz",
    "check_finite",
    "check_stable",
    "coupled_frequencies",
    "damped_eigenvalues",
    "exact_compliance",
    "exact_modes",
    "exact_pull_in_voltage",
    "instability_region",
    "invert_rate",
    "invert_rate_scalar",
    "invert_rate_unchecked",
    "loaded_point",
    "match_drive_voltage",
    "match_sense_voltage",
    "mode_matched_point",
    "natural_frequencies_hz",
    "parse_overrides",
    "pull_in_voltage",
    "rate_error_rad_s",
    "rate_noise_gain_rad_s_per_hz",
    "rate_tolerance_rad_s",
    "split_slope_hz_per_rad_s",
    "stable_mask",
    "static_deflection",
    "whirl_sign",
    "whirl_sign_from_eigenvectors",
]
