"""Galerkin reduced-order model of the spinning CBERB gyroscope, linearised about DC statics.

With v = sum phi_i(x/L) p_i and w = sum psi_j(x/L) q_j (p, q in metres) the equations are

    M_p p'' + C_p p' - Omega G q' + (K_p - Omega^2 A_p) p = 0
    M_q q'' + C_q q' + Omega G^T p' + (K_q - Omega^2 A_q) q = 0

K includes the electrostatic softening at the static equilibrium. One mode per direction
(n = 1) is the paper's model. Matrices are stored nondimensional: masses in units of
rho a b L, stiffnesses in E I_drive / L^3, time in t_ref = sqrt(mass_ref / stiffness_ref).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError
from .modes import Direction, ModeSet, direction_properties, exact_modes, integrals
from .numerics import coefficient_resolution
from .parameters import DeviceParameters, check_finite
from .statics import electrostatic_stiffness, exact_compliance, pull_in_voltage, static_deflection

__all__ = [
    "OperatingPoint",
    "DirectionModel",
    "CharacteristicCoefficients",
    "ReducedPoint",
    "exact_pull_in_voltage",
]


@dataclass(frozen=True)
class DirectionModel:
    """Matrices of one bending direction (nondimensional, see module docstring)."""

    direction: Direction
    modes: ModeSet
    mass: NDArray[np.float64]
    stiffness_elastic: NDArray[np.float64]
    centrifugal: NDArray[np.float64]  # A: stiffness loss per Omega^2
    com_factor: NDArray[np.float64]  # c_i: centre-of-mass displacement per unit p_i
    compliance_m_per_n: float  # reduced-model compliance at the centre of mass
    pull_in_v: float
    vdc: float
    deflection_m: float
    electrostatic_k: float  # N/m at the centre of mass (dimensional)
    stiffness: NDArray[np.float64]  # elastic minus electrostatic (nondimensional)

    @property
    def pull_in_margin(self) -> float:
        """1 - V / V_pull-in."""
        return 1.0 - self.vdc / self.pull_in_v


@dataclass(frozen=True)
class CharacteristicCoefficients:
    """Coefficients of Eq. (7) for n = 1, nondimensional (x = omega^2 t_ref^2, u = (Omega t_ref)^2).

    Fields: mass ``m_*``, stiffness ``k_*`` (electrostatic softening included) and
    centrifugal stiffness loss per unit u ``a_*`` of the first sense (``p``) and drive
    (``q``) mode, and the gyroscopic coupling ``g``. The properties are the coefficients of

        C4 x^2 - C2(u) x + E(u) = 0,  C4 = c4,  C2 = c20 + c21 u,  E = e0 + e2_coef u + e4 u^2

    (``e2_coef`` and ``e4`` are named by the power of Omega they multiply), and of the
    split relation C4^2 (x2 - x1)^2 = C2^2 - 4 C4 E = d0 + d1 u + d2 u^2, where d0 = delta0^2
    and d1, d2 combine ``delta0``, ``delta1``, ``sigma0``, ``sigma1`` and ``g``. Each is
    computed once per instance (the per-sample inversions read them every sample).
    """

    m_p: float
    m_q: float
    k_p: float
    k_q: float
    a_p: float
    a_q: float
    g: float

    @cached_property
    def c4(self) -> float:
        return self.m_p * self.m_q

    @cached_property
    def c20(self) -> float:
        return self.m_p * self.k_q + self.m_q * self.k_p

    @cached_property
    def c21(self) -> float:
        return self.g**2 - self.m_p * self.a_q - self.m_q * self.a_p

    @cached_property
    def e0(self) -> float:
        return self.k_p * self.k_q

    @cached_property
    def e2_coef(self) -> float:
        """E2 of Eq. (7): coefficient of u (Omega^2) in E."""
        return -(self.k_p * self.a_q + self.k_q * self.a_p)

    @cached_property
    def e4(self) -> float:
        return self.a_p * self.a_q

    # Split relation C4^2 (x2 - x1)^2 = d0 + d1 u + d2 u^2, free of cancellation.
    @cached_property
    def delta0(self) -> float:
        return self.m_p * self.k_q - self.m_q * self.k_p

    @cached_property
    def delta1(self) -> float:
        return -(self.m_p * self.a_q - self.m_q * self.a_p)

    @cached_property
    def sigma0(self) -> float:
        return self.c20

    @cached_property
    def sigma1(self) -> float:
        return -(self.m_p * self.a_q + self.m_q * self.a_p)

    @cached_property
    def detuning_resolution(self) -> float:
        """Round-off of the detuning delta0 = m_p k_q - m_q k_p (``model.numerics``)."""
        return coefficient_resolution(self.m_p * self.k_q, self.m_q * self.k_p)

    @cached_property
    def d0(self) -> float:
        return self.delta0**2

    @cached_property
    def d1(self) -> float:
        return 2 * self.delta0 * self.delta1 + 2 * self.g**2 * self.sigma0

    @cached_property
    def d2(self) -> float:
        return self.delta1**2 + 2 * self.g**2 * self.sigma1 + self.g**4


def _direction_model(
    device: DeviceParameters,
    direction: Direction,
    n_modes: int,
    vdc: float,
    mass_ref: float,
    stiffness_ref: float,
    beam_rotary_inertia: bool,
) -> DirectionModel:
    props = direction_properties(device, direction)
    modes = exact_modes(device, direction, n_modes)
    length = device.beam_length
    body_rot = props.body_rotary_inertia
    lam0 = integrals(modes, modes, 0, 0)
    lam1 = integrals(modes, modes, 1, 1)
    lam2 = integrals(modes, modes, 2, 2)
    _, slope = modes.tip()
    com = modes.com_factor()
    rot = props.section_rotary_inertia / length if beam_rotary_inertia else 0.0
    mass = (
        device.beam_mass_per_length * length * lam0
        + rot * lam1
        + device.body_mass * np.outer(com, com)
        + body_rot / length**2 * np.outer(slope, slope)
    )
    centrifugal = (
        device.beam_mass_per_length * length * lam0
        - rot * lam1
        + device.body_mass * np.outer(com, com)
        + props.centrifugal_body_inertia / length**2 * np.outer(slope, slope)
    )
    k_elastic = props.bending_stiffness / length**3 * lam2
    compliance = float(com @ np.linalg.solve(k_elastic, com))
    vpi = pull_in_voltage(device, compliance)
    name = f"vdc_{direction.value}"
    deflection = float(static_deflection(device, compliance, vdc, name=name))
    k_e = float(electrostatic_stiffness(device, deflection, vdc))
    stiffness = (k_elastic - k_e * np.outer(com, com)) / stiffness_ref
    return DirectionModel(
        direction=direction,
        modes=modes,
        mass=mass / mass_ref,
        stiffness_elastic=k_elastic / stiffness_ref,
        centrifugal=centrifugal / mass_ref,
        com_factor=com,
        compliance_m_per_n=compliance,
        pull_in_v=vpi,
        vdc=vdc,
        deflection_m=deflection,
        electrostatic_k=k_e,
        stiffness=stiffness,
    )


@dataclass(frozen=True)
class OperatingPoint:
    """The device at one pair of bias voltages: everything the frequencies need.

    Args:
        device: geometry and material.
        vdc_drive: DC bias of the bottom (drive, w) electrode, V.
        vdc_sense: DC bias of the side (sense, v) electrode, V.
        n_modes: assumed modes per direction (1 is the paper's model).
        quality_factor: Q of every mode (math.inf: undamped).
        beam_rotary_inertia: keep the beam's section rotary inertia (alpha terms of Eq. 3).
    """

    device: DeviceParameters = field(default_factory=DeviceParameters)
    vdc_drive: float = 0.0
    vdc_sense: float = 0.0
    n_modes: int = 1
    quality_factor: float = math.inf
    beam_rotary_inertia: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "vdc_drive",
            check_finite("vdc_drive", self.vdc_drive, unit="V", non_negative=True),
        )
        object.__setattr__(
            self,
            "vdc_sense",
            check_finite("vdc_sense", self.vdc_sense, unit="V", non_negative=True),
        )
        q = float(self.quality_factor)
        if math.isnan(q) or q <= 0.5:
            raise ParameterError(
                f"quality_factor={self.quality_factor!r}; allowed: > 0.5 (underdamped) or inf"
            )
        # Build eagerly so that an invalid bias fails at construction, never later.
        _ = self.sense, self.drive

    @cached_property
    def mass_ref(self) -> float:
        """Reference mass rho a b L, kg."""
        return self.device.beam_mass_per_length * self.device.beam_length

    @cached_property
    def stiffness_ref(self) -> float:
        """Reference stiffness E I_drive / L^3, N/m."""
        d = self.device
        return d.youngs_modulus * d.area_moment_drive / d.beam_length**3

    @cached_property
    def time_ref_s(self) -> float:
        """t_ref = sqrt(mass_ref / stiffness_ref), s (the paper's kappa)."""
        return math.sqrt(self.mass_ref / self.stiffness_ref)

    def _build(self, direction: Direction, vdc: float) -> DirectionModel:
        return _direction_model(
            self.device,
            direction,
            self.n_modes,
            vdc,
            self.mass_ref,
            self.stiffness_ref,
            self.beam_rotary_inertia,
        )

    @cached_property
    def sense(self) -> DirectionModel:
        return self._build(Direction.SENSE, self.vdc_sense)

    @cached_property
    def drive(self) -> DirectionModel:
        return self._build(Direction.DRIVE, self.vdc_drive)

    @cached_property
    def gyroscopic(self) -> NDArray[np.float64]:
        """G (sense x drive), nondimensional in mass_ref: coupling per unit Omega."""
        d = self.device
        j11, j22, j33 = d.body_inertias
        length = d.beam_length
        ps, pd = self.sense.modes, self.drive.modes
        _, slope_s = ps.tip()
        _, slope_d = pd.tip()
        g = (
            2 * d.beam_mass_per_length * length * integrals(ps, pd, 0, 0)
            + 2 * d.body_mass * np.outer(self.sense.com_factor, self.drive.com_factor)
            + (j33 + j22 - j11) / length**2 * np.outer(slope_s, slope_d)
        )
        return np.asarray(g / self.mass_ref)

    @cached_property
    def damping(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Modal damping (C_p, C_q) from the quality factor, nondimensional."""
        out = []
        for dm in (self.sense, self.drive):
            if math.isinf(self.quality_factor):
                out.append(np.zeros_like(dm.mass))
                continue
            # Same Q in each unbiased mode: C = M Phi diag(omega_i / Q) Phi^T M, Phi M-orthonormal.
            w2, vecs = _generalised_eigh(dm.stiffness_elastic, dm.mass)
            mv = dm.mass @ vecs
            out.append(mv @ np.diag(np.sqrt(w2) / self.quality_factor) @ mv.T)
        return out[0], out[1]

    @cached_property
    def coefficients(self) -> CharacteristicCoefficients:
        """Scalar coefficients of the single-mode model (first mode of each direction)."""
        s, d = self.sense, self.drive
        return CharacteristicCoefficients(
            m_p=float(s.mass[0, 0]),
            m_q=float(d.mass[0, 0]),
            k_p=float(s.stiffness[0, 0]),
            k_q=float(d.stiffness[0, 0]),
            a_p=float(s.centrifugal[0, 0]),
            a_q=float(d.centrifugal[0, 0]),
            g=float(self.gyroscopic[0, 0]),
        )

    def uncoupled_frequencies_hz(self, direction: Direction | str) -> NDArray[np.float64]:
        """Natural frequencies of one direction at Omega = 0 with this bias, Hz, ascending."""
        dm = self.sense if Direction(direction) is Direction.SENSE else self.drive
        w2, _ = _generalised_eigh(dm.stiffness, dm.mass)
        return np.asarray(np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi * self.time_ref_s))

    def with_bias(
        self, *, vdc_drive: float | None = None, vdc_sense: float | None = None
    ) -> OperatingPoint:
        """Same device and options at other bias voltages."""
        return OperatingPoint(
            self.device,
            self.vdc_drive if vdc_drive is None else vdc_drive,
            self.vdc_sense if vdc_sense is None else vdc_sense,
            self.n_modes,
            self.quality_factor,
            self.beam_rotary_inertia,
        )


class ReducedPoint(NamedTuple):
    """What the closed forms read of an operating point: its coefficients and time unit.

    The inversion and the single-mode frequencies take it in place of an ``OperatingPoint``
    where the stiffnesses differ from the point's own (a perturbed or compensated device).
    """

    coefficients: CharacteristicCoefficients
    time_ref_s: float


def _generalised_eigh(
    k: NDArray[np.float64], m: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    from scipy.linalg import eigh

    w2, vecs = eigh(k, m)
    return np.asarray(w2), np.asarray(vecs)


def exact_pull_in_voltage(device: DeviceParameters, direction: Direction | str) -> float:
    """Pull-in voltage from beam-theory compliance (the n -> infinity limit of the model)."""
    props = direction_properties(device, Direction(direction))
    return pull_in_voltage(device, exact_compliance(device, props.bending_stiffness))
