"""Performance grades of a gyroscope and the unit conversions of IEEE Std 952 reports.

The grades are those of Yazdi, Ayazi and Najafi, "Micromachined inertial sensors",
Proc. IEEE 86(8), 1998, Table 1:

=================  ===================  ==============  ==============
parameter          rate grade           tactical grade  inertial grade
=================  ===================  ==============  ==============
ARW, deg/sqrt(h)   > 0.5                0.5 to 0.05     < 0.001
bias drift, deg/h  10 to 1000           0.1 to 10       < 0.01
=================  ===================  ==============  ==============

A gyroscope's grade is the worse of the two a parameter at a time gives; the table leaves
gaps (ARW between 0.001 and 0.05 deg/sqrt(h), bias between 0.01 and 0.1 deg/h), which count
as tactical here. Better than the inertial bounds on both is ``navigation``.
"""

from __future__ import annotations

import math

__all__ = [
    "GRADES",
    "arw_deg_per_sqrt_h",
    "bias_deg_per_h",
    "grade",
]

GRADES = ("navigation", "tactical", "rate")
_ARW_BOUNDS_DEG_PER_SQRT_H = (0.001, 0.5)  # navigation at or below, tactical at or below
_BIAS_BOUNDS_DEG_PER_H = (0.01, 10.0)


def arw_deg_per_sqrt_h(arw_rad_s_per_sqrt_hz: float) -> float:
    """Angle random walk N from rad/s/sqrt(Hz) (= rad/sqrt(s)) to deg/sqrt(h)."""
    return math.degrees(arw_rad_s_per_sqrt_hz) * 60.0


def bias_deg_per_h(bias_rad_s: float) -> float:
    """A rate from rad/s to deg/h."""
    return math.degrees(bias_rad_s) * 3600.0


def _one(value: float, bounds: tuple[float, float]) -> int:
    if value <= bounds[0]:
        return 0
    if value <= bounds[1]:
        return 1
    return 2


def grade(arw_deg_per_sqrt_h: float | None, bias_instability_deg_per_h: float | None) -> str:
    """``navigation``, ``tactical`` or ``rate``: the worse of the two parameters' grades.

    A parameter that is None (not measured) does not count; with neither, ``rate``.
    """
    ranks = []
    if arw_deg_per_sqrt_h is not None:
        ranks.append(_one(arw_deg_per_sqrt_h, _ARW_BOUNDS_DEG_PER_SQRT_H))
    if bias_instability_deg_per_h is not None:
        ranks.append(_one(bias_instability_deg_per_h, _BIAS_BOUNDS_DEG_PER_H))
    return GRADES[max(ranks)] if ranks else GRADES[-1]
