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
as tactical here. Inertial is called ``navigation``. One table for the Allan report
(:mod:`cberb_ros.sensor.allan`) and the noise budget (:mod:`cberb_ros.sensor.budget`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

__all__ = [
    "GRADES",
    "GRADE_ORDER",
    "arw_deg_per_sqrt_h",
    "arw_rad_s_per_sqrt_hz",
    "bias_deg_per_h",
    "bias_rad_s",
    "grade",
    "grade_of_arw",
    "grade_of_bias_instability",
]

_RAD_TO_DEG = 180.0 / math.pi


# --- units --------------------------------------------------------------------------------


def arw_deg_per_sqrt_h(n_rad_s_per_sqrt_hz: float) -> float:
    """Angle random walk in deg/sqrt(h) from rad/s/sqrt(Hz) (= rad/sqrt(s))."""
    return n_rad_s_per_sqrt_hz * _RAD_TO_DEG * 60.0


def arw_rad_s_per_sqrt_hz(n_deg_per_sqrt_h: float) -> float:
    """Angle random walk in rad/s/sqrt(Hz) from deg/sqrt(h)."""
    return n_deg_per_sqrt_h / (_RAD_TO_DEG * 60.0)


def bias_deg_per_h(b_rad_s: float) -> float:
    """A rate (bias instability, drift) in deg/h from rad/s."""
    return b_rad_s * _RAD_TO_DEG * 3600.0


def bias_rad_s(b_deg_per_h: float) -> float:
    """A rate in rad/s from deg/h."""
    return b_deg_per_h / (_RAD_TO_DEG * 3600.0)


# --- grades ---------------------------------------------------------------------------------

GRADE_ORDER = ("rate", "tactical", "navigation")
"""Worst to best."""

GRADES: Mapping[str, Mapping[str, tuple[float, float]]] = {
    # grade: quantity -> (lower, upper) bound of Yazdi et al., Table 1 (inf: open).
    "rate": {"arw_deg_per_sqrt_h": (0.5, math.inf), "bias_deg_per_h": (10.0, 1000.0)},
    "tactical": {"arw_deg_per_sqrt_h": (0.05, 0.5), "bias_deg_per_h": (0.1, 10.0)},
    "navigation": {"arw_deg_per_sqrt_h": (0.0, 0.001), "bias_deg_per_h": (0.0, 0.01)},
}
"""Yazdi, Ayazi and Najafi, Proc. IEEE 86(8), 1998, Table 1 (navigation = their "inertial")."""


def _grade_of(value: float, quantity: str) -> str:
    """The best grade whose upper bound ``value`` meets.

    Navigation needs a value below its bound; tactical one at or below its upper bound
    (values between the tactical and navigation ranges, which the table leaves open, are
    tactical); anything above is rate grade, also beyond the rate range (rate or worse).
    """
    if not math.isfinite(value) or value < 0:
        msg = f"{quantity}={value!r}; allowed: a finite value >= 0"
        raise ValueError(msg)
    if value < GRADES["navigation"][quantity][1]:
        return "navigation"
    if value <= GRADES["tactical"][quantity][1]:
        return "tactical"
    return "rate"


def grade_of_arw(arw_deg_per_sqrt_h: float) -> str:
    """The grade the angle random walk alone meets (see :func:`grade`)."""
    return _grade_of(arw_deg_per_sqrt_h, "arw_deg_per_sqrt_h")


def grade_of_bias_instability(bias_instability_deg_per_h: float) -> str:
    """The grade the bias instability alone meets (see :func:`grade`)."""
    return _grade_of(bias_instability_deg_per_h, "bias_deg_per_h")


def grade(arw_deg_per_sqrt_h: float | None, bias_instability_deg_per_h: float | None) -> str:
    """The grade of a gyro: the worse of what its ARW and its bias instability each meet.

    Either may be None (not measured); the grade then follows the other.

    Raises:
        ValueError: Both are None, or a value is negative or not finite.
    """
    grades = []
    if arw_deg_per_sqrt_h is not None:
        grades.append(grade_of_arw(arw_deg_per_sqrt_h))
    if bias_instability_deg_per_h is not None:
        grades.append(grade_of_bias_instability(bias_instability_deg_per_h))
    if not grades:
        msg = "grade needs the angle random walk, the bias instability or both"
        raise ValueError(msg)
    return min(grades, key=GRADE_ORDER.index)
