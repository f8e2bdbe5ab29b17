"""How the operating point moves with what a real device does not hold still.

The error sources of a frequency-modulated gyroscope act on the stiffness of its modes:
a bias voltage that is not exactly its nominal value changes the electrostatic softening,
and a temperature changes Young's modulus and, through thermal expansion, the gap. This
module gives, at an operating point, the derivatives of the single-mode stiffnesses k_p
(sense) and k_q (drive) of ``OperatingPoint.coefficients`` (nondimensional, in that point's
own units) with respect to each bias and to temperature, the same for the rest
frequencies in Hz, the physical modal mass of each mode referred to the end body's centre
of mass (for the Brownian floor), and the Brownian frequency noise of a self-sustained mode.

Electrostatics (see ``statics``): with compliance c at the centre of mass, deflection d and
k_e = eps A V^2 / (g - d)^3, the equilibrium d = c eps A V^2 / (2 (g - d)^2) gives

    dd/dV   = c eps A V / (g - d)^2 / (1 - c k_e)
    dk_e/dV = k_e (2 / V + 3 / (g - d) dd/dV)

Temperature (see ``thermal``): the elastic stiffness scales as E s (s the length factor),
masses stay, and u = d / g solves u (1 - u)^2 = r with r proportional to 1 / (E s^2), so

    d k_el / dT = k_el (tc_E + alpha)
    d k_e / dT  = k_e (3 / (1 - u) du/dT - alpha),   du/dT = -r (tc_E + 2 alpha) / ((1 - u)(1 - 3u))

Everything is for the first mode of each direction, which is what the nodes' single-mode
model (``n_modes=1``) uses; the frequency derivatives hold for any n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .errors import ParameterError
from .modes import Direction
from .reduced import CharacteristicCoefficients, DirectionModel, OperatingPoint, _generalised_eigh
from .thermal import SILICON, ThermalProperties, device_at

__all__ = [
    "BOLTZMANN_J_PER_K",
    "ModeErrors",
    "brownian_frequency_psd_hz2_per_hz",
    "check_amplitude",
    "coefficients_at",
    "frequency_temperature_derivative_hz_per_k",
    "frequency_voltage_derivative_hz_per_v",
    "mode_errors",
    "modal_mass_at_com_kg",
    "stiffness_at_temperature",
    "stiffness_temperature_derivative",
    "stiffness_voltage_derivative",
]

BOLTZMANN_J_PER_K = 1.380649e-23  # exact (SI 2019)


def _model(op: OperatingPoint, direction: Direction | str) -> DirectionModel:
    return op.sense if Direction(direction) is Direction.SENSE else op.drive


def _first_mode(dm: DirectionModel) -> tuple[float, np.ndarray]:
    """Squared nondimensional frequency and M-normalised vector of the direction's mode 1."""
    w2, vecs = _generalised_eigh(dm.stiffness, dm.mass)
    return float(w2[0]), np.asarray(vecs[:, 0])


def modal_mass_at_com_kg(op: OperatingPoint, direction: Direction | str) -> float:
    """Physical modal mass (kg) of the direction's first mode, referred to the body's CoM.

    The mode's kinetic energy (beam, body translation, body rotation) divided by
    (omega x0)^2 / 2, where x0 is the centre of mass's amplitude: with the mode vector v
    normalised to v^T M v = 1 (nondimensional mass), m = mass_ref / (c . v)^2.
    """
    dm = _model(op, direction)
    _, v = _first_mode(dm)
    y = float(dm.com_factor @ v)
    return op.mass_ref / (y * y)


def _dke_dv(op: OperatingPoint, dm: DirectionModel) -> float:
    """d k_e / dV (N/m per V) at the direction's bias."""
    v = dm.vdc
    if v == 0.0:
        return 0.0
    dev = op.device
    gd = dev.gap - dm.deflection_m
    c = dm.compliance_m_per_n
    dd_dv = c * dev.permittivity * dev.electrode_area * v / gd**2 / (1.0 - c * dm.electrostatic_k)
    return dm.electrostatic_k * (2.0 / v + 3.0 / gd * dd_dv)


def _dke_dt(op: OperatingPoint, dm: DirectionModel, thermal: ThermalProperties) -> float:
    """d k_e / dT (N/m per K) at the direction's bias, at the reference temperature."""
    if dm.vdc == 0.0:
        return 0.0
    tc, alpha = thermal.youngs_modulus_tc_per_k, thermal.thermal_expansion_per_k
    u = dm.deflection_m / op.device.gap
    r = u * (1.0 - u) ** 2
    du_dt = -r * (tc + 2.0 * alpha) / ((1.0 - u) * (1.0 - 3.0 * u))
    return dm.electrostatic_k * (3.0 / (1.0 - u) * du_dt - alpha)


def stiffness_voltage_derivative(op: OperatingPoint, direction: Direction | str) -> float:
    """d k / dV of the direction's single-mode stiffness (``coefficients.k_p``/``k_q``), 1/V."""
    dm = _model(op, direction)
    c0 = float(dm.com_factor[0])
    return -_dke_dv(op, dm) * c0 * c0 / op.stiffness_ref


def stiffness_temperature_derivative(
    op: OperatingPoint, direction: Direction | str, thermal: ThermalProperties = SILICON
) -> float:
    """d k / dT of the direction's single-mode stiffness, 1/K, in ``op``'s own units."""
    dm = _model(op, direction)
    c0 = float(dm.com_factor[0])
    tc, alpha = thermal.youngs_modulus_tc_per_k, thermal.thermal_expansion_per_k
    k_el = float(dm.stiffness_elastic[0, 0])
    return k_el * (tc + alpha) - _dke_dt(op, dm, thermal) * c0 * c0 / op.stiffness_ref


def _frequency_derivative(
    op: OperatingPoint, dm: DirectionModel, dk_e: float, dk_el: float
) -> float:
    """d f1 / dx (Hz per unit x) for dK = dk_el K_el - dk_e c c^T / k_ref (nondimensional)."""
    w2, v = _first_mode(dm)
    y = float(dm.com_factor @ v)
    dw2 = dk_el * float(v @ dm.stiffness_elastic @ v) - dk_e * y * y / op.stiffness_ref
    return dw2 / (2.0 * math.sqrt(w2)) / (2.0 * math.pi * op.time_ref_s)


def frequency_voltage_derivative_hz_per_v(op: OperatingPoint, direction: Direction | str) -> float:
    """d f / dV (Hz/V) of the direction's first rest frequency, analytic (any n_modes)."""
    dm = _model(op, direction)
    return _frequency_derivative(op, dm, _dke_dv(op, dm), 0.0)


def frequency_temperature_derivative_hz_per_k(
    op: OperatingPoint, direction: Direction | str, thermal: ThermalProperties = SILICON
) -> float:
    """d f / dT (Hz/K) of the direction's first rest frequency, analytic (any n_modes)."""
    dm = _model(op, direction)
    tc, alpha = thermal.youngs_modulus_tc_per_k, thermal.thermal_expansion_per_k
    return _frequency_derivative(op, dm, _dke_dt(op, dm, thermal), tc + alpha)


def stiffness_at_temperature(
    op: OperatingPoint, temperature_k: float, thermal: ThermalProperties = SILICON
) -> tuple[float, float]:
    """Exact single-mode (k_p, k_q) at ``temperature_k``, in ``op``'s units (the re-solve).

    The device is re-dimensioned (``device_at``) and its operating point rebuilt at the same
    biases; the stiffnesses are converted to ``op``'s nondimensional units (its masses are
    the same: mass is conserved and the mode shapes scale with the device).
    """
    hot = OperatingPoint(
        device_at(op.device, thermal, temperature_k),
        op.vdc_drive,
        op.vdc_sense,
        op.n_modes,
        op.quality_factor,
        op.beam_rotary_inertia,
    )
    scale = hot.stiffness_ref / op.stiffness_ref
    return float(hot.sense.stiffness[0, 0]) * scale, float(hot.drive.stiffness[0, 0]) * scale


def coefficients_at(
    op: OperatingPoint, *, k_p: float | None = None, k_q: float | None = None
) -> CharacteristicCoefficients:
    """``op.coefficients`` with the stiffnesses replaced (the perturbed device)."""
    c = op.coefficients
    return replace(c, k_p=c.k_p if k_p is None else k_p, k_q=c.k_q if k_q is None else k_q)


def brownian_frequency_psd_hz2_per_hz(
    frequency_hz: float,
    modal_mass_kg: float,
    quality_factor: float,
    temperature_k: float,
    amplitude_m: float,
) -> float:
    """One-sided white frequency noise S_f (Hz^2/Hz) of a self-sustained mode.

    S_f = f0 k_B T / (2 pi Q E_c) with the carrier energy E_c = m (2 pi f0)^2 x0^2 / 2:
    Leeson's 1/f^2 term written for the frequency (Ekinci and Roukes, Rev. Sci. Instrum. 76,
    061101, 2005; Cleland and Roukes, J. Appl. Phys. 92, 2758, 2002). ``modal_mass_kg`` and
    ``amplitude_m`` must refer to the same point (the body's centre of mass here).
    """
    if math.isinf(quality_factor):
        return 0.0
    carrier_j = 0.5 * modal_mass_kg * (2.0 * math.pi * frequency_hz) ** 2 * amplitude_m**2
    return (
        frequency_hz
        * BOLTZMANN_J_PER_K
        * temperature_k
        / (2.0 * math.pi * quality_factor * carrier_j)
    )


def check_amplitude(op: OperatingPoint, direction: Direction | str, amplitude_m: float) -> float:
    """The carrier amplitude, refused where the body would come within a third of the gap.

    The static deflection plus the amplitude must stay below g / 3 (the displacement at
    which the static equilibrium is lost): beyond it the electrostatic force is far from
    linear and the loop would pull the body in.
    """
    name = f"amplitude_{Direction(direction).value}_m"
    if not (math.isfinite(amplitude_m) and amplitude_m > 0):
        raise ParameterError(f"{name}={amplitude_m!r} m; allowed: a finite amplitude > 0 m")
    dm = _model(op, direction)
    limit = op.device.gap / 3.0 - dm.deflection_m
    if amplitude_m >= limit:
        raise ParameterError(
            f"{name}={amplitude_m:g} m with the static deflection {dm.deflection_m:.4g} m comes "
            f"within a third of the {op.device.gap:g} m gap; allowed: < {limit:.4g} m at "
            f"vdc_{Direction(direction).value}={dm.vdc:g} V"
        )
    return amplitude_m


@dataclass(frozen=True)
class ModeErrors:
    """One direction's error sensitivities at an operating point (first mode)."""

    direction: str
    frequency_hz: float
    modal_mass_kg: float
    dk_dv_per_v: float  # d k / dV, nondimensional stiffness per volt
    dk_dt_per_k: float  # d k / dT, per kelvin
    df_dv_hz_per_v: float
    df_dt_hz_per_k: float


def mode_errors(
    op: OperatingPoint, direction: Direction | str, thermal: ThermalProperties = SILICON
) -> ModeErrors:
    """Everything the error model needs of one direction, computed once."""
    d = Direction(direction)
    return ModeErrors(
        direction=d.value,
        frequency_hz=float(op.uncoupled_frequencies_hz(d)[0]),
        modal_mass_kg=modal_mass_at_com_kg(op, d),
        dk_dv_per_v=stiffness_voltage_derivative(op, d),
        dk_dt_per_k=stiffness_temperature_derivative(op, d, thermal),
        df_dv_hz_per_v=frequency_voltage_derivative_hz_per_v(op, d),
        df_dt_hz_per_k=frequency_temperature_derivative_hz_per_k(op, d, thermal),
    )
