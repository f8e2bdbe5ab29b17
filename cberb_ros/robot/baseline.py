"""The Gaussian baseline matched to a CBERB gyroscope: the same white-noise density.

The CBERB gyro's angle random walk N comes from its noise budget at its settings
(``cberb_ros.sensor.budget``, the sources' white terms in quadrature); the gz-sensors
Gaussian gyro gets ``stddev = N sqrt(fs)`` per sample at the sample rate fs, so both
integrate to the same angle random walk. The bias terms are the baseline's own (by default
gz-sensors' ADIS16448 example, ``ADIS16448_BIAS``): the CBERB gyro has its bias sources in
the budget too, and the comparison shows what each gyro's errors do to the attitude.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ..sensor.budget import budget_of
from ..sensor.settings import defaults
from .gaussian_imu import ADIS16448_BIAS, GaussianGyroNoise, stddev_for_arw

__all__ = ["cberb_arw_rad_s_per_sqrt_hz", "cberb_rest_error_rad_s", "matched_gaussian_noise"]


def _budget(values: Mapping[str, Any] | None) -> Any:
    v = dict(defaults())
    v.update(values or {})
    v["sensitive_axis"] = "x"  # the budget of one device; each gyro is one (the spread aside)
    return budget_of(v)


def cberb_rest_error_rad_s(
    specific_force_m_s2: Any, values: Mapping[str, Any] | None = None
) -> list[float]:
    """Each gyro's rate error at rest under a specific force (sensor frame), rad/s.

    At zero rate near mode matching the FM gyro reads the split the acceleration reopens:
    the budget's dead band per device axis (``g_dead_band_rad_s_per_m_s2``) times the force's
    component on that axis. Gyro x has its (axial, sense, drive) axes on (x, y, z), gyro y
    on (y, z, x), gyro z on (z, x, y). The dead band is V-shaped, not linear: where a force
    loads more than one device axis their shares add here, an upper bound. With
    ``mode_match_tracking`` the loop closes the split again: 0 once it has settled.
    """
    if values is not None and values.get("mode_match_tracking"):
        # The loop retunes each drive bias until the rest split is closed again.
        return [0.0, 0.0, 0.0]
    dead_band = _budget(values).acceleration["g_dead_band_rad_s_per_m_s2"]
    f = [float(c) for c in specific_force_m_s2]
    out = []
    for i in range(3):
        axial, sense, drive = i, (i + 1) % 3, (i + 2) % 3
        out.append(
            dead_band["axial"] * abs(f[axial])
            + dead_band["sense"] * abs(f[sense])
            + dead_band["drive"] * abs(f[drive])
        )
    return out


def cberb_arw_rad_s_per_sqrt_hz(values: Mapping[str, Any] | None = None) -> float:
    """The CBERB gyro's angle random walk at these gyro_sim settings (defaults: None)."""
    return float(_budget(values).arw_rad_s_per_sqrt_hz)


def matched_gaussian_noise(
    sample_rate_hz: float,
    values: Mapping[str, Any] | None = None,
    *,
    bias: GaussianGyroNoise = ADIS16448_BIAS,
) -> GaussianGyroNoise:
    """``bias``'s bias terms with the white noise of the CBERB gyro at ``values``."""
    stddev = stddev_for_arw(cberb_arw_rad_s_per_sqrt_hz(values), sample_rate_hz)
    return dataclasses.replace(bias, stddev_rad_s=stddev)
