"""The acceleration the sensor feels, per sample: sensor frame to device frame, stiffness shift.

Frame. ``sensitive_axis`` (x, y or z of the sensor frame, REP 103) is the device's axis 1,
the beam and spin axis; the other two follow cyclically, right-handed:

    sensitive_axis   axial   sense (axis 2, v)   drive (axis 3, w)
    x                x       y                   z
    y                y       z                   x
    z                z       x                   y

The input is what an IMU's ``linear_acceleration`` carries: the specific force in m/s^2,
gravity included (+9.81 m/s^2 on the up axis at rest); ``model.acceleration`` gives the
sign convention of the load.

Per sample. The exact response (``model.acceleration.loaded_point``) is a static re-solve,
far too slow per sample; ``AccelerationModel`` holds, per operating point, a cubic in each
component for the shift of each single-mode stiffness:

    dk_p = P_axial(f_axial) + (P_sense(f_sense) + x_p f_axial f_sense)
    dk_q = Q_axial(f_axial) + (Q_drive(f_drive) + x_q f_axial f_drive)

each P(f) = ((b3 f + b2) f + b1) f with b1 the analytic derivative at zero and b2, b3 set so
that P meets the exact re-solve at +/- ``span_m_s2`` (16 g); the cross coefficient x (the
axial load's geometric stiffness changes the lateral compliance) is the exact re-solve's
mixed difference at the four corners (+/- span, +/- span). Against the exact re-solve the
frequencies are within 1.2e-5 Hz along each axis and 2e-5 Hz anywhere in the 16 g cube at
the default point (test/sensor/test_sensor_acceleration.py), where the shifts reach 8.8 Hz;
beyond the span the cubics extrapolate. The estimator does not know the acceleration: the
shift reaches the rate estimate as an error, which is the point of the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..interfaces import AXES
from ..model.acceleration import (
    STANDARD_GRAVITY_M_S2,
    acceleration_derivatives,
    loaded_point,
)
from ..model.errors import ParameterError, PullInError
from ..model.reduced import OperatingPoint

__all__ = [
    "DEFAULT_SPAN_M_S2",
    "AccelerationModel",
    "acceleration_model",
    "device_axes",
    "to_device_frame",
]

DEFAULT_SPAN_M_S2 = 16.0 * STANDARD_GRAVITY_M_S2


def device_axes(sensitive_axis: str) -> tuple[int, int, int]:
    """Sensor-frame indices (0 = x) of the device's (axial, sense, drive) axes."""
    if sensitive_axis not in AXES:
        raise ParameterError(f"sensitive_axis={sensitive_axis!r}; allowed: {', '.join(AXES)}")
    i = AXES.index(sensitive_axis)
    return i, (i + 1) % 3, (i + 2) % 3


def to_device_frame(acceleration_m_s2: ArrayLike, sensitive_axis: str) -> NDArray[np.float64]:
    """Sensor-frame specific force (..., 3) as device-frame (axial, sense, drive), m/s^2."""
    a = np.asarray(acceleration_m_s2, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ParameterError(
            f"acceleration_m_s2 has shape {a.shape}; allowed: (3,) or (n, 3) in m/s^2 (x, y, z)"
        )
    return np.asarray(a[..., list(device_axes(sensitive_axis))])


Cubic = tuple[float, float, float]


def _cubic(slope: float, plus: float, minus: float, span: float) -> Cubic:
    b2 = (plus + minus) / (2.0 * span * span)
    b3 = ((plus - minus) / (2.0 * span) - slope) / (span * span)
    return slope, b2, b3


def _eval(c: Cubic, f: float) -> float:
    return ((c[2] * f + c[1]) * f + c[0]) * f


@dataclass(frozen=True)
class AccelerationModel:
    """Per-sample stiffness shifts of one operating point under a sensor-frame acceleration.

    Attributes:
        axes: sensor-frame indices of (axial, sense, drive).
        p_axial, p_sense, q_axial, q_drive: cubic coefficients (b1, b2, b3) of dk_p and dk_q
            (nondimensional, ``op.coefficients`` units) per m/s^2, m^2/s^4, m^3/s^6.
        p_cross, q_cross: coefficients of f_axial f_sense in dk_p and f_axial f_drive in dk_q.
        span_m_s2: where the cubics meet the exact re-solve.
    """

    axes: tuple[int, int, int]
    p_axial: Cubic
    p_sense: Cubic
    q_axial: Cubic
    q_drive: Cubic
    p_cross: float
    q_cross: float
    span_m_s2: float

    def shift(self, ax: float, ay: float, az: float) -> tuple[float, float]:
        """(dk_p, dk_q) at one sensor-frame specific force, plain floats (the hot path)."""
        a = (ax, ay, az)
        i, j, k = self.axes
        fa, fs, fd = a[i], a[j], a[k]
        return (
            _eval(self.p_axial, fa) + (_eval(self.p_sense, fs) + self.p_cross * fa * fs),
            _eval(self.q_axial, fa) + (_eval(self.q_drive, fd) + self.q_cross * fa * fd),
        )

    def shifts(
        self, acceleration_m_s2: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``shift`` over an (n, 3) array, the same operations (bit for bit)."""
        a = np.asarray(acceleration_m_s2, dtype=float)
        i, j, k = self.axes
        fa, fs, fd = a[:, i], a[:, j], a[:, k]

        def ev(c: Cubic, f: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(((c[2] * f + c[1]) * f + c[0]) * f)

        return (
            ev(self.p_axial, fa) + (ev(self.p_sense, fs) + self.p_cross * fa * fs),
            ev(self.q_axial, fa) + (ev(self.q_drive, fd) + self.q_cross * fa * fd),
        )


@lru_cache(maxsize=32)
def acceleration_model(
    op: OperatingPoint, sensitive_axis: str = "x", span_m_s2: float = DEFAULT_SPAN_M_S2
) -> AccelerationModel:
    """The cubics of ``op`` (computed once per operating point and axis).

    A bias so close to pull-in that ``span_m_s2`` along sense or drive would pull the body
    in (within about 1.3 % of pull-in for 16 g and Table 1) gets the largest span, halving,
    that does not; ``span_m_s2`` of the result says which.

    Raises:
        ParameterError: a span that is not finite and positive.
    """
    if not (math.isfinite(span_m_s2) and span_m_s2 > 0):
        raise ParameterError(f"span_m_s2={span_m_s2!r}; allowed: a finite span > 0 m/s^2")
    for _ in range(60):
        try:
            return _fit(op, device_axes(sensitive_axis), span_m_s2)
        except PullInError:
            span_m_s2 /= 2.0
    raise ParameterError(f"no acceleration span keeps {op.vdc_sense:g} V / {op.vdc_drive:g} V")


def _fit(op: OperatingPoint, axes: tuple[int, int, int], span_m_s2: float) -> AccelerationModel:
    """The cubics through the exact re-solve at +/- ``span_m_s2`` (PullInError beyond it)."""
    der = acceleration_derivatives(op)
    zero = loaded_point(op, (0.0, 0.0, 0.0)).coefficients

    def ends(j: int) -> tuple[tuple[float, float], tuple[float, float]]:
        f = [0.0, 0.0, 0.0]
        f[j] = span_m_s2
        up = loaded_point(op, f).coefficients
        f[j] = -span_m_s2
        down = loaded_point(op, f).coefficients
        return (up.k_p - zero.k_p, down.k_p - zero.k_p), (up.k_q - zero.k_q, down.k_q - zero.k_q)

    def cross(j: int) -> tuple[float, float]:
        """Mixed difference of (k_p, k_q) in (f_axial, f_j) at the four corners."""
        out = [0.0, 0.0]
        for sa in (1.0, -1.0):
            for sj in (1.0, -1.0):
                f = [sa * span_m_s2, 0.0, 0.0]
                f[j] = sj * span_m_s2
                c = loaded_point(op, f).coefficients
                out[0] += sa * sj * c.k_p
                out[1] += sa * sj * c.k_q
        return out[0] / (4 * span_m_s2**2), out[1] / (4 * span_m_s2**2)

    (pa_up, pa_dn), (qa_up, qa_dn) = ends(0)
    (ps_up, ps_dn), _ = ends(1)
    _, (qd_up, qd_dn) = ends(2)
    return AccelerationModel(
        axes=axes,
        p_axial=_cubic(der.dk_p[0], pa_up, pa_dn, span_m_s2),
        p_sense=_cubic(der.dk_p[1], ps_up, ps_dn, span_m_s2),
        q_axial=_cubic(der.dk_q[0], qa_up, qa_dn, span_m_s2),
        q_drive=_cubic(der.dk_q[2], qd_up, qd_dn, span_m_s2),
        p_cross=cross(1)[0],
        q_cross=cross(2)[1],
        span_m_s2=span_m_s2,
    )
