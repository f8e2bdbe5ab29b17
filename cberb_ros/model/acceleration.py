"""The device under a linear acceleration: static deflection, frequencies, rate error.

Frame and sign. The device's own axes are axial (axis 1, along the beam, the spin axis),
sense (axis 2, v, toward the side electrode) and drive (axis 3, w, toward the bottom
electrode). The input is the specific force f (m/s^2) an accelerometer on those axes
reads, gravity included, as an IMU's ``linear_acceleration``: at rest with an axis up it
reads +9.81 m/s^2 on that axis. In the device's frame every mass element carries the load
-rho f per volume, so f > 0 along sense or drive pushes the end body away from its
electrode (the gap opens) and f < 0 closes it.

Lateral load (sense or drive direction), in the Galerkin space of ``reduced``
(v = sum phi_i(x / L) p_i, p in metres): the beam's distributed load -rho A f and the body's
-M f at its centre of mass (which includes the moment -M f e about the tip) give the
generalised load b_i = -f (rho A L int phi_i + M c_i), c_i = phi_i(1) + e/L phi_i'(1).
The electrode force acts at the centre of mass through d = c . p, so the equilibrium
K p = F(d) c + b reduces to the scalar d = d_a + C F(d), with C = c . K^-1 c (the
compliance of ``statics``) and d_a = c . K^-1 b the inertial deflection alone. With the
effective gap g' = g - d_a this is the unloaded cubic: d = d_a + g' u(r'),
r' = C eps A V^2 / (2 g'^3), pull-in at V_pi (g' / g)^(3/2). The mode shapes do not change
with the load; the electrostatic stiffness eps A V^2 / (g - d)^3 does.

Axial load: the tension N(x) = -f_axial (rho A (L - x) + M) changes the bending stiffness
through the geometric stiffness K_g = int N v'^2 plus the body's own term -M f_axial e
theta_L^2 (its centre of mass moves inward as the body turns), for both bending
directions alike; it enters the statics (compliance, pull-in) and the dynamics. The
beam's axial stretch (E A / L, ~4e5 times the bending stiffness) moves no gap and is
neglected; so is the overlap change of one electrode under the other direction's
deflection (each electrode is narrower than the body).

Order in the acceleration: each direction has one electrode, so the bias already pulls the
body off its rest position and a lateral load changes the gap, hence k_e and the
frequency, to first order (a balanced pair of electrodes would make it second order).
At zero bias a lateral load moves no frequency at all (linear beam); the axial load
always does, at first order, and much less.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, PullInError
from .gyroscopic import frequency_pair_scalar
from .inversion import invert_rate_scalar
from .modes import Direction, _quadrature, exact_modes
from .parameters import DeviceParameters
from .reduced import CharacteristicCoefficients, DirectionModel, OperatingPoint, ReducedPoint
from .reduced import _generalised_eigh as _eigh
from .statics import deflection_ratio

__all__ = [
    "DEVICE_AXES",
    "STANDARD_GRAVITY_M_S2",
    "AccelerationDerivatives",
    "LoadedDirection",
    "LoadedPoint",
    "acceleration_derivatives",
    "check_specific_force",
    "geometric_stiffness_n_per_m",
    "inertial_load_n",
    "loaded_point",
    "rate_error_rad_s",
]

DEVICE_AXES = ("axial", "sense", "drive")
STANDARD_GRAVITY_M_S2 = 9.80665  # exact (CGPM 1901)


def check_specific_force(specific_force_m_s2: ArrayLike) -> tuple[float, float, float]:
    """The device-frame specific force (axial, sense, drive) as three finite floats."""
    f = np.asarray(specific_force_m_s2, dtype=float)
    if f.shape != (3,):
        raise ParameterError(
            f"acceleration has shape {f.shape}; allowed: three components (axial, sense, drive)"
        )
    if not np.all(np.isfinite(f)):
        raise ParameterError(
            f"acceleration_m_s2={f.tolist()!r} is not finite; allowed: finite m/s^2"
        )
    return float(f[0]), float(f[1]), float(f[2])


@lru_cache(maxsize=64)
def _loads(
    device: DeviceParameters, direction: Direction, n_modes: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(b per unit lateral f in N, K_g per unit axial f in N/m) of one direction, SI."""
    modes = exact_modes(device, direction, n_modes)
    length = device.beam_length
    x, w = _quadrature()
    phi = modes.evaluate(x, 0)
    com = modes.com_factor()
    m_line, m_body = device.beam_mass_per_length, device.body_mass
    load = -(m_line * length * (phi @ w) + m_body * com)
    # N(xi) per unit f: -(rho A L (1 - xi) + M); slopes per unit p are phi'(xi) / L.
    slope = modes.evaluate(x, 1)
    tension = -(m_line * length * (1.0 - x) + m_body)
    beam = (slope * (w * tension)) @ slope.T / length
    _, tip_slope = modes.tip()
    body = -m_body * device.eccentricity / length**2 * np.outer(tip_slope, tip_slope)
    return np.asarray(load), np.asarray(beam + body)


def inertial_load_n(op: OperatingPoint, direction: Direction | str) -> NDArray[np.float64]:
    """Generalised inertial load b (N per m/s^2 of lateral specific force), per mode."""
    return _loads(op.device, Direction(direction), op.n_modes)[0]


def geometric_stiffness_n_per_m(
    op: OperatingPoint, direction: Direction | str
) -> NDArray[np.float64]:
    """Geometric stiffness K_g (N/m per m/s^2 of axial specific force), SI, per mode pair."""
    return _loads(op.device, Direction(direction), op.n_modes)[1]


@dataclass(frozen=True)
class LoadedDirection:
    """One bending direction at its static equilibrium under bias and acceleration."""

    direction: Direction
    lateral_m_s2: float
    axial_m_s2: float
    compliance_m_per_n: float  # at the centre of mass, geometric stiffness included
    pull_in_v: float
    inertial_deflection_m: float  # d_a: the centre of mass's deflection under inertia alone
    deflection_m: float  # d: under bias and inertia, toward the electrode
    electrostatic_k: float  # N/m at the new gap
    coordinates_m: NDArray[np.float64]  # Galerkin coordinates p of the equilibrium
    stiffness: NDArray[np.float64]  # nondimensional (op's units), electrostatic softening in


def _loaded_direction(
    op: OperatingPoint, dm: DirectionModel, lateral: float, axial: float
) -> LoadedDirection:
    dev = op.device
    k_ref = op.stiffness_ref
    load, k_geo = _loads(dev, dm.direction, op.n_modes)
    k_total = dm.stiffness_elastic * k_ref + axial * k_geo
    if np.linalg.eigvalsh(k_total)[0] <= 0.0:
        raise ParameterError(
            f"axial acceleration {axial:g} m/s^2 buckles the beam in {dm.direction.value} "
            "(geometric stiffness beyond the bending stiffness); allowed: a smaller |axial| load"
        )
    com = dm.com_factor
    x_c = np.linalg.solve(k_total, com)
    x_b = np.linalg.solve(k_total, load * lateral)
    c = float(com @ x_c)
    d_a = float(com @ x_b)
    eps_a = dev.permittivity * dev.electrode_area
    gap = dev.gap - d_a
    v = dm.vdc
    name = f"vdc_{dm.direction.value}"
    if gap <= 0.0:
        raise PullInError(
            f"{lateral:g} m/s^2 along {dm.direction.value} drives the body onto its electrode "
            f"(inertial deflection {d_a:.4g} m against the {dev.gap:g} m gap)"
        )
    vpi = math.sqrt(8 * gap**3 / (27 * c * eps_a))
    if v >= vpi:
        raise PullInError(
            f"{name}={v:.6g} V is at or beyond pull-in at {vpi:.6g} V under {lateral:g} m/s^2 "
            f"along {dm.direction.value}; allowed: 0 <= {name} < {vpi:.6g} V"
        )
    r = c * eps_a * v * v / (2 * gap**3)
    d = d_a + gap * float(deflection_ratio(r))
    free = dev.gap - d
    force = eps_a * v * v / (2 * free * free)
    k_e = eps_a * v * v / free**3
    stiffness = (k_total - k_e * np.outer(com, com)) / k_ref
    return LoadedDirection(
        direction=dm.direction,
        lateral_m_s2=lateral,
        axial_m_s2=axial,
        compliance_m_per_n=c,
        pull_in_v=vpi,
        inertial_deflection_m=d_a,
        deflection_m=d,
        electrostatic_k=k_e,
        coordinates_m=np.asarray(force * x_c + x_b),
        stiffness=np.asarray(stiffness),
    )


@dataclass(frozen=True)
class LoadedPoint:
    """An operating point under a constant specific force (axial, sense, drive), m/s^2."""

    op: OperatingPoint
    specific_force_m_s2: tuple[float, float, float]

    @cached_property
    def sense(self) -> LoadedDirection:
        f = self.specific_force_m_s2
        return _loaded_direction(self.op, self.op.sense, f[1], f[0])

    @cached_property
    def drive(self) -> LoadedDirection:
        f = self.specific_force_m_s2
        return _loaded_direction(self.op, self.op.drive, f[2], f[0])

    def direction(self, direction: Direction | str) -> LoadedDirection:
        return self.sense if Direction(direction) is Direction.SENSE else self.drive

    @cached_property
    def coefficients(self) -> CharacteristicCoefficients:
        """The point's single-mode coefficients with the loaded stiffnesses (masses, the
        centrifugal and Coriolis terms do not change)."""
        return replace(
            self.op.coefficients,
            k_p=float(self.sense.stiffness[0, 0]),
            k_q=float(self.drive.stiffness[0, 0]),
        )

    @property
    def reduced(self) -> ReducedPoint:
        return ReducedPoint(self.coefficients, self.op.time_ref_s)

    def uncoupled_frequencies_hz(self, direction: Direction | str) -> NDArray[np.float64]:
        """Rest frequencies of one direction (all ``n_modes``) at the loaded equilibrium, Hz."""
        ld = self.direction(direction)
        dm = self.op.sense if ld.direction is Direction.SENSE else self.op.drive
        w2, _ = _eigh(ld.stiffness, dm.mass)
        return np.asarray(np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi * self.op.time_ref_s))


def loaded_point(op: OperatingPoint, specific_force_m_s2: ArrayLike) -> LoadedPoint:
    """The operating point under a constant device-frame specific force (see module doc).

    Raises:
        ParameterError: a non-finite force, or an axial load that buckles the beam.
        PullInError: a lateral load that closes the gap or brings the bias past pull-in.
    """
    lp = LoadedPoint(op, check_specific_force(specific_force_m_s2))
    _ = lp.sense, lp.drive  # fail here, not at first use
    return lp


def rate_error_rad_s(
    op: OperatingPoint, specific_force_m_s2: ArrayLike, rate_rad_s: float
) -> float:
    """Exact re-solve: the estimate's error (rad/s) at this rate under this specific force.

    The true pair is the closed form at the loaded stiffnesses; the estimator, which does not
    know the acceleration, inverts it with the point's own coefficients. The whirl sign is
    the rate's (at zero rate the ideal sensor's: the estimate is then the magnitude).
    """
    lp = loaded_point(op, specific_force_m_s2)
    c = lp.coefficients
    pair = frequency_pair_scalar(c, op.time_ref_s, rate_rad_s, c.k_p, c.k_q)
    if pair is None:
        raise ParameterError(f"omega={rate_rad_s:g} rad/s is not stable under this load")
    wg = rate_rad_s * c.g
    est, ok = invert_rate_scalar(op, pair[0], pair[1], (wg > 0) - (wg < 0))
    if not ok:
        raise ParameterError(
            f"omega={rate_rad_s:g} rad/s: under {list(lp.specific_force_m_s2)!r} m/s^2 the pair "
            "has no rate (the split closed below the point's rest split)"
        )
    return est - rate_rad_s


@dataclass(frozen=True)
class AccelerationDerivatives:
    """First-order (analytic) derivatives at zero load, per m/s^2 along (axial, sense, drive).

    ``dk_p`` and ``dk_q`` are of ``op.coefficients.k_p`` / ``k_q`` (nondimensional);
    ``df_sense_hz`` and ``df_drive_hz`` of each direction's first rest frequency (Hz).
    """

    dk_p: tuple[float, float, float]
    dk_q: tuple[float, float, float]
    df_sense_hz: tuple[float, float, float]
    df_drive_hz: tuple[float, float, float]


def _direction_derivatives(
    op: OperatingPoint, dm: DirectionModel
) -> tuple[float, float, float, float]:
    """(dk/df_axial, dk/df_lateral, df/df_axial, df/df_lateral) of the first mode."""
    dev = op.device
    k_ref = op.stiffness_ref
    load, k_geo = _loads(dev, dm.direction, op.n_modes)
    k_el = dm.stiffness_elastic * k_ref
    com = dm.com_factor
    x_c = np.linalg.solve(k_el, com)
    c = float(com @ x_c)
    k_e = dm.electrostatic_k
    free = dev.gap - dm.deflection_m
    force = k_e * free / 2.0
    amplify = 1.0 - c * k_e
    # Lateral: d = d_a + C F(d), dd/df = (dd_a/df) / (1 - C k_e), dk_e/dd = 3 k_e / (g - d).
    dke_lat = 3.0 * k_e / free * float(x_c @ load) / amplify
    # Axial: dC/df = -x_c K_g x_c, dd/df = F dC/df / (1 - C k_e).
    dke_ax = 3.0 * k_e / free * force * -float(x_c @ k_geo @ x_c) / amplify
    dk_lat_mat = -dke_lat * np.outer(com, com)
    dk_ax_mat = k_geo - dke_ax * np.outer(com, com)
    w2, vecs = _eigh(dm.stiffness, dm.mass)
    v = vecs[:, 0]
    scale = 1.0 / (2.0 * math.sqrt(float(w2[0]))) / (2.0 * math.pi * op.time_ref_s) / k_ref
    return (
        float(dk_ax_mat[0, 0]) / k_ref,
        float(dk_lat_mat[0, 0]) / k_ref,
        float(v @ dk_ax_mat @ v) * scale,
        float(v @ dk_lat_mat @ v) * scale,
    )


def acceleration_derivatives(op: OperatingPoint) -> AccelerationDerivatives:
    """Analytic first-order derivatives of the stiffnesses and rest frequencies in f."""
    sk_ax, sk_lat, sf_ax, sf_lat = _direction_derivatives(op, op.sense)
    dk_ax, dk_lat, df_ax, df_lat = _direction_derivatives(op, op.drive)
    return AccelerationDerivatives(
        dk_p=(sk_ax, sk_lat, 0.0),
        dk_q=(dk_ax, 0.0, dk_lat),
        df_sense_hz=(sf_ax, sf_lat, 0.0),
        df_drive_hz=(df_ax, 0.0, df_lat),
    )
