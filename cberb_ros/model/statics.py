"""Static deflection of the end body under a DC bias and the pull-in voltage.

The electrode pulls the body's centre of mass with the parallel-plate force
F = eps A V^2 / (2 (g - d)^2). With the beam's compliance c at the centre of mass
(c = d / F), equilibrium is the cubic u (1 - u)^2 = r, u = d / g, r = c eps A V^2 / (2 g^3).
It has a root u <= 1/3 while r <= 4/27; r = 4/27 is pull-in.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, PullInError
from .numerics import coefficient_resolution
from .parameters import DeviceParameters

__all__ = [
    "exact_compliance",
    "pull_in_voltage",
    "static_deflection",
    "deflection_ratio",
    "electrostatic_stiffness",
]


def exact_compliance(device: DeviceParameters, bending_stiffness: float) -> float:
    """Beam-theory compliance (m/N) at the body's centre of mass for a force there.

    Tip force F and moment F e give d = F (L^3/3 + e L^2 + e^2 L) / (E I).
    """
    length, e = device.beam_length, device.eccentricity
    return (length**3 / 3 + e * length**2 + e**2 * length) / bending_stiffness


def pull_in_voltage(device: DeviceParameters, compliance_m_per_n: float) -> float:
    """Static pull-in voltage (V) of an electrode acting on a spring of this compliance."""
    g = device.gap
    return math.sqrt(
        8 * g**3 / (27 * compliance_m_per_n * device.permittivity * device.electrode_area)
    )


def static_deflection(
    device: DeviceParameters,
    compliance_m_per_n: float,
    vdc: ArrayLike,
    *,
    name: str = "vdc",
) -> NDArray[np.float64]:
    """Stable static deflection d (m) of the centre of mass toward the electrode.

    Raises:
        PullInError: a voltage at or beyond pull-in (no equilibrium), naming the limit.
        ParameterError: a NaN, infinite or negative voltage.
    """
    v = np.asarray(vdc, dtype=float)
    if not np.all(np.isfinite(v)):
        bad = v[~np.isfinite(v)].flat[0]
        raise ParameterError(f"{name}={bad!r} is not finite; allowed: 0 <= {name} < pull-in")
    if np.any(v < 0):
        bad = v[v < 0].flat[0]
        raise ParameterError(
            f"{name}={bad:g} V is negative; allowed: 0 <= {name} < pull-in "
            "(the force depends on V^2, give the magnitude)"
        )
    g = device.gap
    # Decide against the reported limit less its round-off (model.numerics): the limit's last
    # bits differ between BLAS kernels (its compliance is a quadrature), and within 256 eps of
    # it no equilibrium is worth computing, so those voltages are refused on every machine.
    limit = pull_in_voltage(device, compliance_m_per_n)
    below = limit - coefficient_resolution(limit)
    if np.any(v >= below):
        bad = float(v[v >= below].flat[0])
        raise PullInError(
            f"{name}={bad:.6g} V is at or beyond pull-in at {limit:.6g} V (within 256 eps of "
            f"it counts as at); allowed: 0 <= {name} < {below!r} V"
        )
    r = compliance_m_per_n * device.permittivity * device.electrode_area * v**2 / (2 * g**3)
    return np.asarray(deflection_ratio(r) * g)


def deflection_ratio(r: ArrayLike) -> NDArray[np.float64]:
    """Smallest root u of u (1 - u)^2 = r (0 <= r <= 4/27): the stable deflection per gap."""
    r = np.asarray(r, dtype=float)
    # Smallest root of u^3 - 2u^2 + u - r = 0 in closed (trigonometric) form.
    # r may round to just above 4/27 for V a few ulp below V_pi: the clip gives u = 1/3 there.
    theta = np.arccos(np.clip(13.5 * r - 1.0, -1.0, 1.0))
    u = (4.0 / 3.0) * np.cos(theta / 6.0 - 2.0 * np.pi / 3.0) ** 2
    # Newton polish for full relative accuracy at small r (where arccos loses digits).
    for _ in range(2):
        f = u * (1 - u) ** 2 - r
        df = (1 - u) * (1 - 3 * u)
        safe = df > 1e-6
        u = np.where(safe, u - f / np.where(safe, df, 1.0), u)
    return np.asarray(u)


def electrostatic_stiffness(
    device: DeviceParameters, deflection_m: ArrayLike, vdc: ArrayLike
) -> NDArray[np.float64]:
    """Negative stiffness eps A V^2 / (g - d)^3 (N/m) linearised at the equilibrium."""
    d = np.asarray(deflection_m, dtype=float)
    v = np.asarray(vdc, dtype=float)
    return np.asarray(device.permittivity * device.electrode_area * v**2 / (device.gap - d) ** 3)
