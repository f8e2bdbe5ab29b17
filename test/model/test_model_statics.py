"""Static deflection under DC bias, pull-in, and the approach of the frequency to zero.

Independent paths: the pull-in formula is rebuilt here from beam theory; the static
root is checked against the cubic and numpy.roots; the frequency near pull-in against
the single-mode asymptote f / f0 = sqrt((1 - 3u) / (1 - u)) -> (6 eps)^(1/4), where
u = d / g and eps = 1 - V / V_pi.

Recorded values: Table 1 as printed (E = 160 GPa) gives 34.3071 V (single-mode sense),
34.3045 V (single-mode drive) and 34.3042 V (exact beam). With E = 169 GPa the single-
mode model gives 35.2588 V (sense) and 35.2562 V (drive) against the paper's 35.263 V.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    ParameterError,
    PullInError,
    coupled_frequencies,
    exact_pull_in_voltage,
    static_deflection,
)

PAPER_PULL_IN_V = 35.263
E_PAPER = 169e9


def _beam_theory_pull_in(device: DeviceParameters, area_moment: float) -> float:
    length, e = device.beam_length, device.eccentricity
    c = (length**3 / 3 + e * length**2 + e**2 * length) / (device.youngs_modulus * area_moment)
    return math.sqrt(8 * device.gap**3 / (27 * c * device.permittivity * device.electrode_area))


def test_table1_pull_in_recorded() -> None:
    """Table 1 as printed: ~34.3 V (pinned to 1e-6 so a change in the model shows)."""
    op = OperatingPoint(DeviceParameters())
    assert_allclose(op.sense.pull_in_v, 34.3070972, rtol=1e-6)
    assert_allclose(op.drive.pull_in_v, 34.3045488, rtol=1e-6)
    assert_allclose(exact_pull_in_voltage(DeviceParameters(), "sense"), 34.3042276, rtol=1e-6)


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_paper_pull_in_with_silicon_110_modulus(direction: str) -> None:
    """E = 169 GPa: the single-mode model is within 0.05% of the paper's 35.263 V."""
    op = OperatingPoint(DeviceParameters(youngs_modulus=E_PAPER))
    assert_allclose(getattr(op, direction).pull_in_v, PAPER_PULL_IN_V, rtol=5e-4)
    # V_pi scales as sqrt(E): the compliance is 1/E.
    op160 = OperatingPoint(DeviceParameters())
    assert_allclose(
        getattr(op, direction).pull_in_v / getattr(op160, direction).pull_in_v,
        math.sqrt(169 / 160),
        rtol=1e-12,
    )


@pytest.mark.parametrize("geometry", [{}, {"beam_width": 8e-6, "beam_thickness": 12e-6}])
def test_exact_pull_in_is_beam_theory(geometry: dict[str, float]) -> None:
    device = DeviceParameters(**geometry)
    a, b = device.beam_width, device.beam_thickness
    assert_allclose(
        exact_pull_in_voltage(device, "sense"),
        _beam_theory_pull_in(device, b * a**3 / 12),
        rtol=1e-12,
    )
    assert_allclose(
        exact_pull_in_voltage(device, "drive"),
        _beam_theory_pull_in(device, a * b**3 / 12),
        rtol=1e-12,
    )


def test_n_mode_pull_in_converges_monotonically_down_to_exact() -> None:
    """Nested Ritz subspaces: compliance grows with n, so V_pi(n) decreases to the exact value."""
    device = DeviceParameters(youngs_modulus=E_PAPER)
    for direction in ("sense", "drive"):
        exact = exact_pull_in_voltage(device, direction)
        v = np.array(
            [getattr(OperatingPoint(device, n_modes=n), direction).pull_in_v for n in range(1, 9)]
        )
        assert np.all(np.diff(v) < 0), v
        assert np.all(v > exact), v - exact
        err = v - exact
        assert err[-1] < err[0] / 50  # 8 modes: about 1/300 of the single-mode error
        assert_allclose(v[-1], exact, rtol=1e-8)


@pytest.mark.parametrize("fraction", [1e-6, 0.01, 0.3, 0.7, 0.95, 0.999999])
def test_static_deflection_solves_the_cubic(fraction: float) -> None:
    """Equilibrium c F(d) = d to 1e-12, the smaller positive root, below g / 3."""
    device = DeviceParameters()
    op = OperatingPoint(device)
    c = op.sense.compliance_m_per_n
    v = fraction * op.sense.pull_in_v
    d = float(static_deflection(device, c, v))
    g, ka = device.gap, device.permittivity * device.electrode_area
    assert_allclose(d, c * ka * v**2 / (2 * (g - d) ** 2), rtol=1e-12)
    assert 0 < d < g / 3
    r = c * ka * v**2 / (2 * g**3)
    roots = np.roots([1.0, -2.0, 1.0, -r])
    real = np.sort(roots[np.abs(roots.imag) < 1e-9].real)
    if fraction < 0.99:  # near the double root numpy.roots itself loses half the digits
        assert_allclose(d / g, real[0], rtol=1e-9)
    # The operating point stores the same equilibrium.
    assert_allclose(op.with_bias(vdc_sense=v).sense.deflection_m, d, rtol=1e-15)


def test_small_voltage_deflection_has_full_relative_accuracy() -> None:
    """At 1 mV u = d / g is 1e-10: series u = r + 2 r^2 + 7 r^3 + 30 r^4 to 1e-13."""
    device = DeviceParameters()
    c = OperatingPoint(device).sense.compliance_m_per_n
    v = np.array([1e-3, 1e-2, 0.1, 1.0])
    d = static_deflection(device, c, v)
    r = c * device.permittivity * device.electrode_area * v**2 / (2 * device.gap**3)
    assert_allclose(d / device.gap, r + 2 * r**2 + 7 * r**3 + 30 * r**4, rtol=1e-13)
    assert_allclose(static_deflection(device, c, 0.0), 0.0, atol=0.0)


_DEVICES = [DeviceParameters(youngs_modulus=e) for e in np.linspace(100e9, 200e9, 41)]


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_pull_in_error_at_and_beyond_pull_in(direction: str) -> None:
    """The model's own V_pi and anything above: PullInError naming 'pull-in' and the value.

    Run over 41 moduli; the last 256 eps below V_pi count as at pull-in (model.numerics),
    so the decision does not hang on the last bit of V_pi.
    """
    for device in _DEVICES:
        base = OperatingPoint(device)
        vpi = getattr(base, direction).pull_in_v
        band = (vpi * (1 - 255 * 2.0**-52), np.nextafter(vpi, 0.0))
        for v in (*band, vpi, np.nextafter(vpi, np.inf), vpi * 1.0001, 2 * vpi, 1e4):
            with pytest.raises(PullInError) as info:
                base.with_bias(**{f"vdc_{direction}": v})
            assert isinstance(info.value, ParameterError)
            assert isinstance(info.value, ValueError)
            msg = str(info.value)
            assert "pull-in" in msg and f"{vpi:.6g}" in msg and f"vdc_{direction}" in msg


def test_static_deflection_raises_for_arrays_naming_the_first_bad_value() -> None:
    device = DeviceParameters()
    c = OperatingPoint(device).sense.compliance_m_per_n
    vpi = OperatingPoint(device).sense.pull_in_v
    with pytest.raises(PullInError, match="pull-in") as info:
        static_deflection(device, c, [1.0, 40.0, 50.0])
    assert "40 V" in str(info.value)
    with pytest.raises(ParameterError, match="nan"):
        static_deflection(device, c, [1.0, float("nan")])
    with pytest.raises(ParameterError, match="negative"):
        static_deflection(device, c, -1.0)
    assert np.all(np.isfinite(static_deflection(device, c, np.linspace(0, vpi, 1001)[:-1])))


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_never_nan_up_to_pull_in(direction: str) -> None:
    """Dense sweep and the last voltages allowed below V_pi: finite, >= 0, no NaN."""
    base = OperatingPoint(DeviceParameters())
    vpi = getattr(base, direction).pull_in_v
    volts = np.concatenate(
        [np.linspace(0.0, vpi, 200, endpoint=False), vpi * (1 - np.logspace(-1, -13, 13))]
    )
    for v in (*volts, vpi * (1 - 300 * 2.0**-52)):
        op = base.with_bias(**{f"vdc_{direction}": float(v)})
        f = op.uncoupled_frequencies_hz(direction)
        assert np.all(np.isfinite(f)) and np.all(f >= 0)
        sw = coupled_frequencies(op, [0.0, 1.0])
        assert np.all(np.isfinite(sw.lower_hz)) and np.all(np.isfinite(sw.upper_hz))


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_frequency_vanishes_at_pull_in_with_quarter_power(direction: str) -> None:
    """f / f0 -> (6 eps)^(1/4) for the single-mode model; fitted exponent 0.25 +/- 0.005."""
    base = OperatingPoint(DeviceParameters())
    vpi = getattr(base, direction).pull_in_v
    f0 = base.uncoupled_frequencies_hz(direction)[0]
    eps = np.logspace(-10, -6, 9)
    ratio = np.array(
        [
            base.with_bias(**{f"vdc_{direction}": vpi * (1 - x)}).uncoupled_frequencies_hz(
                direction
            )[0]
            / f0
            for x in eps
        ]
    )
    # At 1 - 1e-6 the frequency is 5% of its unbiased value, on the asymptote to 0.5%.
    assert ratio[-1] < 0.06
    assert_allclose(ratio, (6 * eps) ** 0.25, rtol=5e-3)
    slope = np.polyfit(np.log(eps), np.log(ratio), 1)[0]
    assert_allclose(slope, 0.25, atol=5e-3)
    # Exact single-mode form in terms of the stored equilibrium u = d / g.
    for x in (1e-6, 1e-3, 0.1, 0.5):
        op = base.with_bias(**{f"vdc_{direction}": vpi * (1 - x)})
        u = getattr(op, direction).deflection_m / op.device.gap
        assert_allclose(
            op.uncoupled_frequencies_hz(direction)[0] / f0,
            math.sqrt((1 - 3 * u) / (1 - u)),
            rtol=1e-9,
        )


def test_quarter_power_holds_for_multi_mode_model() -> None:
    """The saddle-node exponent does not depend on the truncation (n = 3)."""
    base = OperatingPoint(DeviceParameters(), n_modes=3)
    vpi = base.sense.pull_in_v
    eps = np.logspace(-9, -6, 4)
    f = np.array(
        [base.with_bias(vdc_sense=vpi * (1 - x)).uncoupled_frequencies_hz("sense")[0] for x in eps]
    )
    assert_allclose(np.polyfit(np.log(eps), np.log(f), 1)[0], 0.25, atol=5e-3)
