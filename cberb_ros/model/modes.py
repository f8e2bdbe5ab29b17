"""Exact modes of a clamped Euler-Bernoulli beam carrying an eccentric end rigid body.

Nondimensional in the direction's own scales: x = xi L, lambda^4 = rho a b omega^2 L^4 / (E I).
Tip conditions (Hamilton's principle with the body's kinetic energy
1/2 M (w_t + e w_xt)^2 + 1/2 J w_xt^2 at x = L):

    phi''(1)  =  lambda^4 [ Mh eh phi(1) + (Mh eh^2 + Jh) phi'(1) ]
    phi'''(1) = -lambda^4 Mh [ phi(1) + eh phi'(1) ]
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from .errors import ParameterError
from .parameters import DeviceParameters

__all__ = [
    "Direction",
    "DirectionProperties",
    "ModeSet",
    "direction_properties",
    "frequency_determinant",
    "exact_modes",
    "MAX_MODES",
    "integrals",
    "natural_frequencies_hz",
]

MAX_MODES = 8
_QUAD_POINTS = 96


class Direction(StrEnum):
    """Bending direction: sense is v along axis 2, drive is w along axis 3."""

    SENSE = "sense"
    DRIVE = "drive"


@dataclass(frozen=True)
class DirectionProperties:
    """What distinguishes the two bending directions, SI units."""

    bending_stiffness: float  # E I, N m^2
    section_rotary_inertia: float  # rho I per length, kg m
    body_rotary_inertia: float  # J33 (sense) or J22 (drive), kg m^2
    centrifugal_body_inertia: float  # J22 - J11 (sense) or J33 - J11 (drive), kg m^2

    def nondimensional(self, device: DeviceParameters) -> tuple[float, float, float]:
        """(Mh, eh, Jh) in the direction's scales."""
        mass_ref = device.beam_mass_per_length * device.beam_length
        length = device.beam_length
        return (
            device.body_mass / mass_ref,
            device.eccentricity / length,
            self.body_rotary_inertia / (mass_ref * length**2),
        )


def direction_properties(device: DeviceParameters, direction: Direction) -> DirectionProperties:
    """Bending stiffness and inertias of one direction."""
    j11, j22, j33 = device.body_inertias
    if direction is Direction.SENSE:
        area = device.area_moment_sense
        return DirectionProperties(
            device.youngs_modulus * area, device.density * area, j33, j22 - j11
        )
    area = device.area_moment_drive
    return DirectionProperties(device.youngs_modulus * area, device.density * area, j22, j33 - j11)


def _basis_tip(lam: float) -> NDArray[np.float64]:
    """Tip values (derivative order 0..3) of c1 = cosh - cos and s1 = sinh - sin, / cosh(lam)."""
    ch, sh = 1.0, np.tanh(lam)
    co, si = np.cos(lam) / np.cosh(lam), np.sin(lam) / np.cosh(lam)
    return np.array(
        [
            [ch - co, sh - si],
            [lam * (sh + si), lam * (ch - co)],
            [lam**2 * (ch + co), lam**2 * (sh + si)],
            [lam**3 * (sh - si), lam**3 * (ch + co)],
        ]
    )


def _boundary_matrix(lam: float, mh: float, eh: float, jh: float) -> NDArray[np.float64]:
    t = _basis_tip(lam)
    l4 = lam**4
    moment = t[2] - l4 * (mh * eh * t[0] + (mh * eh**2 + jh) * t[1])
    shear = t[3] + l4 * mh * (t[0] + eh * t[1])
    return np.vstack([moment, shear])


def frequency_determinant(lam: float, mh: float, eh: float, jh: float) -> float:
    """Scaled determinant of the tip boundary conditions; its roots are the eigenvalues."""
    d = _boundary_matrix(lam, mh, eh, jh)
    return float((d[0, 0] * d[1, 1] - d[0, 1] * d[1, 0]) / (1.0 + lam**4) ** 2)


@dataclass(frozen=True)
class ModeSet:
    """First n exact modes of one direction, normalised to unit modal mass.

    Normalisation: int phi^2 + Mh (phi(1) + eh phi'(1))^2 + Jh phi'(1)^2 = 1, sign chosen so
    that the body's centre-of-mass displacement phi(1) + eh phi'(1) is positive.
    """

    direction: Direction
    lambdas: NDArray[np.float64]  # (n,)
    coefficients: NDArray[np.float64]  # (n, 2): amplitudes of cosh-cos and sinh-sin
    mh: float
    eh: float
    jh: float

    @property
    def n_modes(self) -> int:
        return int(self.lambdas.size)

    def evaluate(self, xi: NDArray[np.float64] | float, order: int = 0) -> NDArray[np.float64]:
        """Derivative ``order`` (0..3, with respect to xi) of every mode at xi: shape (n, len)."""
        x = np.atleast_1d(np.asarray(xi, dtype=float))
        lam = self.lambdas[:, None]
        z = lam * x[None, :]
        # k-th derivatives of cosh, cos, sinh, sin, scaled by lam^k.
        ch, sh, co, si = np.cosh(z), np.sinh(z), np.cos(z), np.sin(z)
        hyper = (ch, sh) if order % 2 == 0 else (sh, ch)
        # d^k cos(z) = cos(z + k pi/2), d^k sin(z) = sin(z + k pi/2), in units of lam^k.
        dcos = (co, -si, -co, si)[order]
        dsin = (si, co, -si, -co)[order]
        c1 = hyper[0] - dcos
        s1 = hyper[1] - dsin
        a = self.coefficients[:, 0:1]
        b = self.coefficients[:, 1:2]
        return np.asarray(lam**order * (a * c1 + b * s1))

    def tip(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(phi(1), phi'(1)) of every mode."""
        return self.evaluate(1.0, 0)[:, 0], self.evaluate(1.0, 1)[:, 0]

    def com_factor(self) -> NDArray[np.float64]:
        """phi(1) + eh phi'(1): displacement of the body's centre of mass per unit coordinate."""
        v, s = self.tip()
        return v + self.eh * s


@lru_cache(maxsize=64)
def _quadrature() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    x, w = np.polynomial.legendre.leggauss(_QUAD_POINTS)
    return 0.5 * (x + 1.0), 0.5 * w


def integrals(a: ModeSet, b: ModeSet, order_a: int, order_b: int) -> NDArray[np.float64]:
    """Matrix of int_0^1 a_i^(order_a) b_j^(order_b) dxi, by Gauss-Legendre quadrature."""
    x, w = _quadrature()
    fa = a.evaluate(x, order_a)
    fb = b.evaluate(x, order_b)
    return np.asarray((fa * w) @ fb.T)


def _find_roots(n: int, mh: float, eh: float, jh: float) -> NDArray[np.float64]:
    roots: list[float] = []
    step = 0.01
    lo = 1e-6
    f_lo = frequency_determinant(lo, mh, eh, jh)
    while len(roots) < n:
        hi = lo + step
        f_hi = frequency_determinant(hi, mh, eh, jh)
        if f_lo == 0.0:
            roots.append(lo)
        elif f_lo * f_hi < 0:
            roots.append(brentq(frequency_determinant, lo, hi, args=(mh, eh, jh), xtol=1e-15))
        lo, f_lo = hi, f_hi
        if lo > 200:
            raise ParameterError(f"could not bracket {n} roots of the frequency equation")
    return np.array(roots[:n])


@lru_cache(maxsize=256)
def _exact_modes_cached(direction: Direction, n: int, mh: float, eh: float, jh: float) -> ModeSet:
    lambdas = _find_roots(n, mh, eh, jh)
    coeffs = np.empty((n, 2))
    for i, lam in enumerate(lambdas):
        d = _boundary_matrix(lam, mh, eh, jh)
        row = d[0] if np.hypot(*d[0]) >= np.hypot(*d[1]) else d[1]
        # Null vector of the (rank-one) boundary matrix, in the unscaled basis.
        vec = np.array([row[1], -row[0]])
        coeffs[i] = vec / np.hypot(*vec)
    raw = ModeSet(direction, lambdas, coeffs, mh, eh, jh)
    x, w = _quadrature()
    phi = raw.evaluate(x, 0)
    v, s = raw.tip()
    com = v + eh * s
    modal_mass = (phi**2) @ w + mh * com**2 + jh * s**2
    scale = np.sign(np.where(com == 0, 1.0, com)) / np.sqrt(modal_mass)
    return ModeSet(direction, lambdas, coeffs * scale[:, None], mh, eh, jh)


def exact_modes(device: DeviceParameters, direction: Direction, n_modes: int = 1) -> ModeSet:
    """First ``n_modes`` exact modes of ``direction`` (frequency equation roots, shapes)."""
    if not isinstance(n_modes, (int, np.integer)) or not 1 <= n_modes <= MAX_MODES:
        raise ParameterError(f"n_modes={n_modes!r}; allowed: an integer from 1 to {MAX_MODES}")
    props = direction_properties(device, direction)
    mh, eh, jh = props.nondimensional(device)
    return _exact_modes_cached(Direction(direction), int(n_modes), mh, eh, jh)


def natural_frequencies_hz(
    device: DeviceParameters, direction: Direction, n_modes: int = 1
) -> NDArray[np.float64]:
    """Exact uncoupled natural frequencies (Omega = 0, V = 0), Hz, ascending."""
    modes = exact_modes(device, direction, n_modes)
    props = direction_properties(device, direction)
    scale = np.sqrt(props.bending_stiffness / (device.beam_mass_per_length * device.beam_length**4))
    return np.asarray(modes.lambdas**2 * scale / (2 * np.pi))
