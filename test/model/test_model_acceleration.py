"""The device under acceleration: closed forms, the analytic derivatives, the exact rate error.

The finite-element cross-check of the loaded statics and frequencies is in test_model_fem.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import (
    DeviceParameters,
    Direction,
    OperatingPoint,
    ParameterError,
    PullInError,
    exact_compliance,
    loaded_point,
    mode_matched_point,
    rate_error_rad_s,
)
from cberb_ros.model.acceleration import STANDARD_GRAVITY_M_S2 as G0
from cberb_ros.model.acceleration import acceleration_derivatives
from cberb_ros.model.modes import direction_properties

DEVICE = DeviceParameters()


def _lateral(direction: str, f: float) -> tuple[float, float, float]:
    return (0.0, f, 0.0) if direction == "sense" else (0.0, 0.0, f)


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_inertial_deflection_matches_beam_theory(direction: str) -> None:
    """Unbiased, the centre of mass moves by -f (M C + rho A (L^4/8 + e L^3/6) / E I).

    C is the beam-theory compliance at the centre of mass (tip force and its moment M f e).
    Galerkin in the exact modes converges to it: measured 3.5e-4 (n = 1), 1.4e-7 (n = 4),
    1.2e-9 (n = 8).
    """
    ei = direction_properties(DEVICE, Direction(direction)).bending_stiffness
    length, e = DEVICE.beam_length, DEVICE.eccentricity
    f = G0
    closed = -f * (
        DEVICE.body_mass * exact_compliance(DEVICE, ei)
        + DEVICE.beam_mass_per_length * (length**4 / 8 + e * length**3 / 6) / ei
    )
    for n, rtol in ((1, 1e-3), (4, 1e-6), (8, 1e-8)):
        ld = loaded_point(OperatingPoint(DEVICE, n_modes=n), _lateral(direction, f))
        assert_allclose(ld.direction(direction).inertial_deflection_m, closed, rtol=rtol)
        assert ld.direction(direction).deflection_m == ld.direction(direction).inertial_deflection_m
    # About 1.1 nm per g: 5.5e-4 of the 2 um gap.
    assert 1e-9 < -closed < 1.2e-9


def test_unbiased_lateral_load_moves_no_frequency() -> None:
    """At zero bias the beam is linear: a lateral load moves the body, not the frequencies."""
    op = OperatingPoint(DEVICE, n_modes=2)
    lp = loaded_point(op, (0.0, 16 * G0, -16 * G0))
    for d in ("sense", "drive"):
        assert_allclose(lp.uncoupled_frequencies_hz(d), op.uncoupled_frequencies_hz(d), rtol=1e-14)


@pytest.mark.parametrize(("vdc_drive", "vdc_sense"), [(12.21, 5.0), (10.0, 5.0), (25.0, 20.0)])
def test_analytic_derivatives_match_the_exact_re_solve(vdc_drive: float, vdc_sense: float) -> None:
    """First-order dk/df and df/df (analytic) vs central differences of the exact re-solve
    (0.01 g steps): 1e-6 relative (measured 1e-9)."""
    op = OperatingPoint(DEVICE, vdc_drive, vdc_sense, n_modes=2)
    der = acceleration_derivatives(op)
    h = 0.01 * G0
    for j in range(3):
        f = np.zeros(3)
        f[j] = h
        up, down = loaded_point(op, f), loaded_point(op, -f)
        fd_kp = (up.coefficients.k_p - down.coefficients.k_p) / (2 * h)
        fd_kq = (up.coefficients.k_q - down.coefficients.k_q) / (2 * h)
        fd_fs = (
            up.uncoupled_frequencies_hz("sense")[0] - down.uncoupled_frequencies_hz("sense")[0]
        ) / (2 * h)
        fd_fd = (
            up.uncoupled_frequencies_hz("drive")[0] - down.uncoupled_frequencies_hz("drive")[0]
        ) / (2 * h)
        scale_k = max(abs(der.dk_p[j]), abs(der.dk_q[j]))
        scale_f = max(abs(der.df_sense_hz[j]), abs(der.df_drive_hz[j]))
        assert_allclose(der.dk_p[j], fd_kp, rtol=1e-6, atol=1e-9 * scale_k)
        assert_allclose(der.dk_q[j], fd_kq, rtol=1e-6, atol=1e-9 * scale_k)
        assert_allclose(der.df_sense_hz[j], fd_fs, rtol=1e-6, atol=1e-9 * scale_f)
        assert_allclose(der.df_drive_hz[j], fd_fd, rtol=1e-6, atol=1e-9 * scale_f)
    # The sense direction does not feel drive loads and vice versa; axial moves both.
    assert der.dk_p[2] == 0.0 and der.dk_q[1] == 0.0
    assert der.dk_p[0] < 0 and der.dk_q[0] < 0  # compression (f > 0 along the beam) softens


def test_lateral_response_is_first_order_and_signed() -> None:
    """One electrode per direction: the frequency shift is odd in a small lateral load (to
    1 % at 0.1 g) and a load that opens the gap (f > 0) stiffens the mode."""
    op = mode_matched_point(vdc_sense=5.0)
    base = loaded_point(op, (0.0, 0.0, 0.0))
    for d in ("sense", "drive"):
        f0 = base.uncoupled_frequencies_hz(d)[0]
        up = loaded_point(op, _lateral(d, 0.1 * G0)).uncoupled_frequencies_hz(d)[0] - f0
        down = loaded_point(op, _lateral(d, -0.1 * G0)).uncoupled_frequencies_hz(d)[0] - f0
        assert up > 0 > down
        assert_allclose(-down / up, 1.0, rtol=1e-2)


def test_pull_in_moves_with_the_gap() -> None:
    """V_pi under load is V_pi (g' / g)^(3/2), g' = g - d_a: a bias just below the unloaded
    pull-in is refused under a load that closes the gap, and kept under one that opens it."""
    op0 = OperatingPoint(DEVICE, n_modes=2)
    vpi = op0.sense.pull_in_v
    ld = loaded_point(op0, (0.0, -16 * G0, 0.0)).sense
    expected = vpi * ((DEVICE.gap - ld.inertial_deflection_m) / DEVICE.gap) ** 1.5
    assert_allclose(ld.pull_in_v, expected, rtol=1e-9)
    op = OperatingPoint(DEVICE, 0.0, 0.9999 * vpi, n_modes=2)
    with pytest.raises(PullInError, match="pull-in"):
        loaded_point(op, (0.0, -16 * G0, 0.0))
    opened = loaded_point(op, (0.0, 16 * G0, 0.0)).sense
    assert opened.deflection_m < op.sense.deflection_m


def test_axial_buckling_matches_greenhill() -> None:
    """A bare beam (1 nm body) standing on its clamp buckles under its own weight at
    rho A f L^3 / E I = 7.8373 (Greenhill): the 8-mode geometric stiffness keeps 0.1 % below
    it and refuses 0.1 % above it."""
    tiny = DEVICE.with_overrides(
        {"body_length": 1e-9, "body_width": 1e-9, "body_thickness": 1e-9, "eccentricity": 1e-9}
    )
    ei = direction_properties(tiny, Direction.DRIVE).bending_stiffness
    f_crit = 7.83734 * ei / (tiny.beam_mass_per_length * tiny.beam_length**3)
    op = OperatingPoint(tiny, n_modes=8)
    loaded_point(op, (0.999 * f_crit, 0.0, 0.0))
    with pytest.raises(ParameterError, match="buckles"):
        loaded_point(op, (1.001 * f_crit, 0.0, 0.0))
    loaded_point(op, (-10 * f_crit, 0.0, 0.0))  # tension never buckles


def test_bad_acceleration_is_refused() -> None:
    op = OperatingPoint(DEVICE)
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1.0, 2.0)):
        with pytest.raises(ParameterError, match="acceleration"):
            loaded_point(op, bad)
    with pytest.raises(PullInError, match="onto its electrode"):
        loaded_point(op, (0.0, -3e6 * G0, 0.0))


def test_rate_error_is_zero_without_load_and_even_at_matching() -> None:
    """The exact rate error: none without load (to round-off); at mode matching the reopened
    rest split dominates, so the error is nearly even in the load (same sign for +/- 1 g)."""
    op = mode_matched_point(vdc_sense=5.0)
    for rate in (0.5, 10.0, -10.0):
        assert abs(rate_error_rad_s(op, (0.0, 0.0, 0.0), rate)) < 1e-9 * max(1.0, abs(rate))
    up = rate_error_rad_s(op, (0.0, 0.0, G0), 10.0)
    down = rate_error_rad_s(op, (0.0, 0.0, -G0), 10.0)
    assert up > 0 and down > 0
    assert abs(up - down) < 0.05 * up
