"""Amplitude-frequency effect of the electrostatic force, from averaging.

About the static equilibrium the parallel-plate force on the body's centre of mass is, to
third order in the CoM displacement y (h = g - d, beta = eps A V^2 / 2),

    f(y) = k_e y + a2 y^2 + a3 y^3,   k_e = 2 beta / h^3,  a2 = 3 beta / h^4,  a3 = 4 beta / h^5.

A mode of modal mass m (referred to the CoM) and linear stiffness k = m w0^2 (softening
included) then obeys y'' + w0^2 y - (a2 / m) y^2 - (a3 / m) y^3 = 0. Averaging (Krylov and
Bogoliubov, to order A^2, as in Nayfeh and Mook, Nonlinear Oscillations, 1979, sec. 4.1)
gives the frequency at CoM amplitude A

    w = w0 [1 - (3 a3 / (8 k) + 5 a2^2 / (12 k^2)) A^2],

softening on both counts: the cubic term directly, the quadratic one through the second
harmonic and the mean offset it drives. The beam itself is kept linear (no mid-plane
stretching), as in the eigenvalue model.

The two directions soften by different amounts (the shift grows as V^2 / h^5), so a point
matched at vanishing amplitude is detuned at the operating amplitudes. ``amplitude_detuning``
gives that detuning and, to first order in the drive bias (d f / dV from ``sensitivity``),
the drive bias change that matches the modes again at those amplitudes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError
from .inversion import rate_noise_gain_rad_s_per_hz
from .modes import Direction
from .reduced import OperatingPoint
from .sensitivity import frequency_voltage_derivative_hz_per_v, modal_mass_at_com_kg

__all__ = [
    "AmplitudeDetuning",
    "amplitude_detuning",
    "amplitude_frequency_coefficient_hz_per_m2",
    "amplitude_frequency_shift_hz",
    "amplitude_frequency_shift_hz_per_m",
    "amplitude_rate_error_rad_s",
]


def amplitude_frequency_coefficient_hz_per_m2(
    op: OperatingPoint, direction: Direction | str
) -> float:
    """kappa (Hz/m^2, <= 0) of the direction's first rest frequency: f(A) = f0 + kappa A^2."""
    d = Direction(direction)
    dm = op.sense if d is Direction.SENSE else op.drive
    f0 = float(op.uncoupled_frequencies_hz(d)[0])
    if dm.vdc == 0.0:
        return 0.0
    dev = op.device
    beta = 0.5 * dev.permittivity * dev.electrode_area * dm.vdc**2
    h = dev.gap - dm.deflection_m
    a2 = 3.0 * beta / h**4
    a3 = 4.0 * beta / h**5
    k = modal_mass_at_com_kg(op, d) * (2.0 * math.pi * f0) ** 2
    return -f0 * (3.0 * a3 / (8.0 * k) + 5.0 * a2 * a2 / (12.0 * k * k))


def amplitude_frequency_shift_hz(
    op: OperatingPoint, direction: Direction | str, amplitude_m: float
) -> float:
    """Frequency shift (Hz) of the direction's first mode at CoM amplitude ``amplitude_m``."""
    return amplitude_frequency_coefficient_hz_per_m2(op, direction) * amplitude_m**2


def amplitude_frequency_shift_hz_per_m(
    op: OperatingPoint, direction: Direction | str, amplitude_m: float
) -> float:
    """d f / d A (Hz/m) at CoM amplitude ``amplitude_m``: the shift per unit amplitude change."""
    return 2.0 * amplitude_frequency_coefficient_hz_per_m2(op, direction) * amplitude_m


def amplitude_rate_error_rad_s(
    op: OperatingPoint,
    omega_rad_s: float,
    direction: Direction | str,
    amplitude_m: float,
    amplitude_error_m: float,
) -> float:
    """|rate error| (rad/s) that an amplitude-control error of one direction's loop causes.

    Only that mode's frequency moves (by d f / d A times the error), so the split moves by
    as much; the inversion turns it into rate through its noise gain at ``omega_rad_s``.
    """
    df = abs(amplitude_frequency_shift_hz_per_m(op, direction, amplitude_m) * amplitude_error_m)
    return float(df * rate_noise_gain_rad_s_per_hz(op, omega_rad_s))


@dataclass(frozen=True)
class AmplitudeDetuning:
    """Rest frequencies of the two modes at their carrier amplitudes, and the drive trim.

    ``detuning_hz`` is what the amplitude softening adds to the rest split (drive minus
    sense shift); ``split_hz`` the whole rest split at the amplitudes, drive minus sense
    (the linear split plus the detuning; at a mode-matched point the two are equal).
    ``drive_bias_change_v`` added to ``vdc_drive`` brings the drive frequency onto the
    sense frequency at the amplitudes, to first order: -split_hz / ``drive_df_dv_hz_per_v``.
    """

    sense_shift_hz: float
    drive_shift_hz: float
    detuning_hz: float
    split_hz: float
    drive_df_dv_hz_per_v: float
    drive_bias_change_v: float


def amplitude_detuning(
    op: OperatingPoint, amplitude_sense_m: float, amplitude_drive_m: float
) -> AmplitudeDetuning:
    """Rest detuning (Hz) the carrier amplitudes cause at ``op``, and the drive bias trim.

    The trim neglects the change of the amplitude coefficient with the bias (it grows as
    V^2 / h^5) and the curvature of f(V): both are second order in the trim.
    """
    for name, a in (
        ("amplitude_sense_m", amplitude_sense_m),
        ("amplitude_drive_m", amplitude_drive_m),
    ):
        if not (math.isfinite(a) and a >= 0):
            raise ParameterError(f"{name}={a!r} m; allowed: a finite amplitude >= 0 m")
    ds = amplitude_frequency_shift_hz(op, Direction.SENSE, amplitude_sense_m)
    dd = amplitude_frequency_shift_hz(op, Direction.DRIVE, amplitude_drive_m)
    linear = float(op.uncoupled_frequencies_hz(Direction.DRIVE)[0]) - float(
        op.uncoupled_frequencies_hz(Direction.SENSE)[0]
    )
    split = linear + dd - ds
    slope = frequency_voltage_derivative_hz_per_v(op, Direction.DRIVE)
    if slope == 0.0:
        # At 0 V the drive frequency is flat in the bias (the softening goes as V^2).
        raise ParameterError("vdc_drive=0 V: the drive frequency does not move with a small trim")
    return AmplitudeDetuning(
        sense_shift_hz=ds,
        drive_shift_hz=dd,
        detuning_hz=dd - ds,
        split_hz=split,
        drive_df_dv_hz_per_v=slope,
        drive_bias_change_v=-split / slope,
    )
