"""Error sensitivities of the physics core against finite differences and the exact re-solve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    coupled_frequencies,
    mode_matched_point,
)
from cberb_ros.model.errors import ParameterError
from cberb_ros.model.gyroscopic import frequencies_from_coefficients, frequency_pair_scalar
from cberb_ros.model.sensitivity import (
    brownian_frequency_psd_hz2_per_hz,
    check_amplitude,
    coefficients_at,
    frequency_temperature_derivative_hz_per_k,
    frequency_voltage_derivative_hz_per_v,
    modal_mass_at_com_kg,
    stiffness_at_temperature,
    stiffness_temperature_derivative,
    stiffness_voltage_derivative,
)
from cberb_ros.model.thermal import SILICON, ThermalProperties, device_at

DEVICE = DeviceParameters()
POINTS = {
    "matched_5V": mode_matched_point(DEVICE, vdc_sense=5.0),
    "10V_5V": OperatingPoint(DEVICE, 10.0, 5.0),
    "rest_0V": OperatingPoint(DEVICE, 0.0, 0.0),
    "n4_20V": OperatingPoint(DEVICE, 20.0, 15.0, n_modes=4),
}


def _fd(f, x: float, h: float) -> float:  # type: ignore[no-untyped-def]
    """Fourth-order central difference."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


@pytest.mark.parametrize("name", list(POINTS))
@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_df_dv_is_the_finite_difference_to_1e_6(name: str, direction: str) -> None:
    op = POINTS[name]
    v0 = op.vdc_sense if direction == "sense" else op.vdc_drive
    key = "vdc_sense" if direction == "sense" else "vdc_drive"

    def f(v: float) -> float:
        return float(op.with_bias(**{key: v}).uncoupled_frequencies_hz(direction)[0])

    analytic = frequency_voltage_derivative_hz_per_v(op, direction)
    if v0 == 0.0:
        assert analytic == 0.0
        return
    numeric = _fd(f, v0, 1e-3)
    assert_allclose(analytic, numeric, rtol=1e-6)
    assert analytic < 0  # electrostatic softening


def test_sense_df_dv_at_5_v_is_the_notes_figure() -> None:
    # The physics notes: -19.0 Hz/V to leading order, about -19.2 Hz/V in full.
    assert_allclose(
        frequency_voltage_derivative_hz_per_v(POINTS["10V_5V"], "sense"), -19.2, rtol=0.01
    )


@pytest.mark.parametrize("name", ["matched_5V", "10V_5V", "rest_0V"])
@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_dk_dv_is_the_finite_difference(name: str, direction: str) -> None:
    op = POINTS[name]
    key = "vdc_sense" if direction == "sense" else "vdc_drive"
    v0 = getattr(op, key)
    attr = "k_p" if direction == "sense" else "k_q"

    def k(v: float) -> float:
        return float(getattr(op.with_bias(**{key: v}).coefficients, attr))

    analytic = stiffness_voltage_derivative(op, direction)
    if v0 == 0.0:
        assert analytic == 0.0
        return
    assert_allclose(analytic, _fd(k, v0, 1e-3), rtol=1e-6)


@pytest.mark.parametrize("name", list(POINTS))
@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_df_dt_is_the_finite_difference_of_the_resolved_device(name: str, direction: str) -> None:
    op = POINTS[name]

    def f(t: float) -> float:
        hot = OperatingPoint(
            device_at(op.device, SILICON, t), op.vdc_drive, op.vdc_sense, op.n_modes
        )
        return float(hot.uncoupled_frequencies_hz(direction)[0])

    analytic = frequency_temperature_derivative_hz_per_k(op, direction)
    assert_allclose(analytic, _fd(f, 300.0, 0.5), rtol=1e-6)
    # About -30 ppm/K (half of E's -60 ppm/K, plus expansion), more where biased.
    assert -60e-6 < analytic / f(300.0) < -25e-6


def test_the_two_modes_have_different_temperature_coefficients() -> None:
    op = POINTS["matched_5V"]
    s = frequency_temperature_derivative_hz_per_k(op, "sense")
    d = frequency_temperature_derivative_hz_per_k(op, "drive")
    assert abs(s - d) > 1e-3 * abs(s)  # electrostatic shares differ: the split moves with T


@pytest.mark.parametrize("name", ["matched_5V", "10V_5V"])
def test_dk_dt_and_the_linear_stiffness_agree_with_the_resolve(name: str) -> None:
    op = POINTS[name]
    c = op.coefficients
    kp_t = stiffness_temperature_derivative(op, "sense")
    kq_t = stiffness_temperature_derivative(op, "drive")
    kp = _fd(lambda t: stiffness_at_temperature(op, t)[0], 300.0, 0.5)
    kq = _fd(lambda t: stiffness_at_temperature(op, t)[1], 300.0, 0.5)
    assert_allclose([kp_t, kq_t], [kp, kq], rtol=1e-6)
    # First order is good to 1e-6 in frequency for a few kelvin.
    rates = np.array([0.0, 0.5, 10.0, 300.0])
    for dt in (-5.0, -1.0, 2.0, 5.0):
        hot = OperatingPoint(device_at(op.device, SILICON, 300.0 + dt), op.vdc_drive, op.vdc_sense)
        exact = coupled_frequencies(hot, rates)
        lin = frequencies_from_coefficients(
            coefficients_at(op, k_p=c.k_p + kp_t * dt, k_q=c.k_q + kq_t * dt), op.time_ref_s, rates
        )
        assert_allclose(lin.lower_hz, exact.lower_hz, rtol=1e-6)
        assert_allclose(lin.upper_hz, exact.upper_hz, rtol=1e-6)
        # The exact stiffnesses in op's units give the re-solved frequencies to round-off.
        kp_x, kq_x = stiffness_at_temperature(op, 300.0 + dt)
        ex = frequencies_from_coefficients(
            coefficients_at(op, k_p=kp_x, k_q=kq_x), op.time_ref_s, rates
        )
        assert_allclose(ex.lower_hz, exact.lower_hz, rtol=1e-11)


def test_scalar_pair_is_the_vectorised_one_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for op in POINTS.values():
        if op.n_modes != 1:
            continue
        c = op.coefficients
        rates = np.concatenate([rng.uniform(-50, 50, 500), rng.uniform(-1e4, 1e4, 100), [0.0]])
        kp = c.k_p * (1 + rng.normal(0, 1e-4, rates.size))
        kq = c.k_q * (1 + rng.normal(0, 1e-4, rates.size))
        vec = frequencies_from_coefficients(
            coefficients_at(op, k_p=kp, k_q=kq), op.time_ref_s, rates
        )  # type: ignore[arg-type]
        for i in range(rates.size):
            pair = frequency_pair_scalar(
                c, op.time_ref_s, float(rates[i]), float(kp[i]), float(kq[i])
            )
            assert pair == (vec.lower_hz[i], vec.upper_hz[i])
        # Unperturbed, it is coupled_frequencies itself.
        nominal = coupled_frequencies(op, rates)
        assert [
            frequency_pair_scalar(c, op.time_ref_s, float(w), c.k_p, c.k_q) for w in rates
        ] == list(zip(nominal.lower_hz, nominal.upper_hz, strict=True))


def test_modal_mass_is_the_body_mass_order_and_refers_to_the_com() -> None:
    op = POINTS["rest_0V"]
    for direction in ("sense", "drive"):
        m = modal_mass_at_com_kg(op, direction)
        # Body plus a fraction of the beam, less what rotation about the CoM does not move.
        assert (
            DEVICE.body_mass
            < m
            < DEVICE.body_mass + DEVICE.beam_mass_per_length * DEVICE.beam_length
        )


def test_brownian_formula_scales_as_documented() -> None:
    base = brownian_frequency_psd_hz2_per_hz(15e3, 5e-10, 1e4, 300.0, 2e-7)
    assert_allclose(brownian_frequency_psd_hz2_per_hz(15e3, 5e-10, 4e4, 300.0, 2e-7), base / 4)
    assert_allclose(brownian_frequency_psd_hz2_per_hz(15e3, 5e-10, 1e4, 600.0, 2e-7), base * 2)
    assert_allclose(brownian_frequency_psd_hz2_per_hz(15e3, 5e-10, 1e4, 300.0, 4e-7), base / 4)
    # The closed form: f0 kB T / (2 pi Q E_c).
    e_c = 0.5 * 5e-10 * (2 * math.pi * 15e3) ** 2 * (2e-7) ** 2
    assert_allclose(base, 15e3 * 1.380649e-23 * 300.0 / (2 * math.pi * 1e4 * e_c))
    assert brownian_frequency_psd_hz2_per_hz(15e3, 5e-10, math.inf, 300.0, 2e-7) == 0.0


def test_amplitude_within_a_third_of_the_gap_is_refused() -> None:
    op = POINTS["10V_5V"]
    assert check_amplitude(op, "sense", 2e-7) == 2e-7
    with pytest.raises(ParameterError, match="third of the"):
        check_amplitude(op, "drive", DEVICE.gap / 3 - op.drive.deflection_m)
    with pytest.raises(ParameterError, match="amplitude_sense_m"):
        check_amplitude(op, "sense", -1.0)


def test_thermal_properties_are_validated() -> None:
    with pytest.raises(ParameterError, match="youngs_modulus_tc_per_k"):
        ThermalProperties(youngs_modulus_tc_per_k=0.1)
    with pytest.raises(ParameterError, match="temperature_k"):
        device_at(DEVICE, SILICON, -1.0)
    hot = device_at(DEVICE, SILICON, 310.0)
    assert_allclose(hot.body_mass, DEVICE.body_mass, rtol=1e-14)  # mass is conserved
    assert_allclose(hot.gap, DEVICE.gap * (1 + 26e-6))
