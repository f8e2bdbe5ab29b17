"""Closed-form inversion frequencies -> rate, its noise gain, refusals, and mode matching.

Independent paths: the forward model (``coupled_frequencies``) against the inverse; the
noise gain against finite differences of the forward split and against perturbed inverse
calls; a sum-relation estimator written here; the matching voltage in closed form from the
single-mode cubic (f_eff / f = sqrt((1 - 3u) / (1 - u))) against the core's root finder.

Backward stability, mismatched modes at small rates: the split there is quadratic in
Omega (split - split0 = K Omega^2, K ~ 1.9e-4 Hz per (rad/s)^2 at 0 V / 0 V), so at
0.01 rad/s it has moved by only 2e-8 Hz from its rest value, about 1e4 units in the last
place of a 15 kHz frequency. A float64 pair in Hz simply does not carry more than that, so
the inverse can only be asked to be as good as its input: the error is bounded by 4 ulp
of the upper frequency times the noise gain 1 / (d split / d Omega). From 3 rad/s up (and
at mode matching everywhere from 0.01 rad/s) the round trip holds to 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import (
    DeviceParameters,
    InversionError,
    OperatingPoint,
    ParameterError,
    coupled_frequencies,
    invert_rate,
    invert_rate_unchecked,
    match_drive_voltage,
    match_sense_voltage,
    mode_matched_point,
    rate_noise_gain_rad_s_per_hz,
    whirl_sign,
)

DEVICE = DeviceParameters()
MISMATCHED = OperatingPoint(DEVICE)
MISMATCHED_10_5 = OperatingPoint(DEVICE, vdc_drive=10.0, vdc_sense=5.0)
MATCHED = {vs: mode_matched_point(DEVICE, vdc_sense=vs) for vs in (0.0, 5.0)}


def _signed(magnitudes: np.ndarray) -> np.ndarray:
    return np.concatenate([-magnitudes[::-1], magnitudes])


def _round_trip(op: OperatingPoint, w: np.ndarray) -> np.ndarray:
    sw = coupled_frequencies(op, w)
    return invert_rate(op, sw.lower_hz, sw.upper_hz, whirl_sign(op, w))


@pytest.mark.parametrize("vdc_sense", [0.0, 5.0])
def test_round_trip_mode_matched(vdc_sense: float) -> None:
    """Matched: 1e-9 relative from 0.01 to 3e4 rad/s, both signs."""
    op = MATCHED[vdc_sense]
    w = _signed(np.logspace(-2, math.log10(3e4), 41))
    assert_allclose(_round_trip(op, w), w, rtol=1e-9)


@pytest.mark.parametrize("op", [MISMATCHED, MISMATCHED_10_5], ids=["0/0", "10/5"])
def test_round_trip_mismatched_above_3_rad_s(op: OperatingPoint) -> None:
    w = _signed(np.logspace(math.log10(3.0), math.log10(3e4), 31))
    assert_allclose(_round_trip(op, w), w, rtol=1e-9)


@pytest.mark.parametrize("op", [MISMATCHED, MISMATCHED_10_5], ids=["0/0", "10/5"])
def test_round_trip_mismatched_small_rates_is_backward_stable(op: OperatingPoint) -> None:
    """0.01 to 3 rad/s: |error| <= 4 ulp(upper_hz) x noise gain (see module docstring)."""
    w = _signed(np.logspace(-2, math.log10(3.0), 25))
    sw = coupled_frequencies(op, w)
    err = np.abs(_round_trip(op, w) - w)
    bound = 4 * np.spacing(sw.upper_hz) * rate_noise_gain_rad_s_per_hz(op, w)
    assert np.all(err <= bound), (err / bound).max()
    # The information really is at the last bits: 0.01 rad/s moves the split by ~2e-8 Hz.
    moved = float(coupled_frequencies(op, 0.01).split_hz - coupled_frequencies(op, 0.0).split_hz)
    assert 1e-9 < moved < 1e-7


@pytest.mark.parametrize(
    "op", [MISMATCHED, MISMATCHED_10_5, MATCHED[0.0]], ids=["0/0", "10/5", "matched"]
)
def test_rest_pair_inverts_to_about_zero(op: OperatingPoint) -> None:
    """The model's own pair at rest (and at 1e-6 rad/s) is a pair some rate produces.

    Backward-stable bound in Omega^2: |est^2 - Omega^2| <= 4 ulp(upper) / K, K = d split / d
    Omega^2 at rest (mismatched); at matching the bound is linear, 4 ulp x gain.
    """
    w = np.array([0.0, 1e-6, -1e-6, 1e-4])
    sw = coupled_frequencies(op, w)
    est = invert_rate(op, sw.lower_hz, sw.upper_hz, whirl_sign(op, w))
    ulp4 = 4 * np.spacing(sw.upper_hz)
    split0 = float(sw.split_hz[0])
    k = float(coupled_frequencies(op, 1.0).split_hz - split0)  # Hz per (rad/s)^2
    if op is MATCHED[0.0]:
        assert np.all(np.abs(est - w) <= ulp4 / 0.3)
    else:
        assert np.all(np.abs(est**2 - w**2) <= ulp4 / k)
    # Same answer, without raising, from the vectorised unchecked path.
    rate, valid = invert_rate_unchecked(op, sw.lower_hz, sw.upper_hz, whirl_sign(op, w))
    assert np.all(valid)
    assert_allclose(rate, est, rtol=0, atol=0)


@pytest.mark.parametrize(
    ("op", "rates"),
    [
        (MISMATCHED, [1.0, 10.0, 100.0, 1e3, 1e4]),
        (MISMATCHED_10_5, [1.0, 10.0, 1e3, 1e4]),
        (MATCHED[0.0], [0.01, 1.0, 100.0, 1e4]),
        (MATCHED[5.0], [0.01, 1.0, 100.0, 1e4]),
    ],
    ids=["0/0", "10/5", "matched0", "matched5"],
)
def test_noise_gain_is_inverse_split_slope(op: OperatingPoint, rates: list[float]) -> None:
    """Gain vs 1 / central-difference slope of the forward split: 1e-4 (seen <= 1e-6)."""
    w = np.array(rates)
    h = 1e-4 * w
    fd = (coupled_frequencies(op, w + h).split_hz - coupled_frequencies(op, w - h).split_hz) / (
        2 * h
    )
    assert_allclose(rate_noise_gain_rad_s_per_hz(op, w), 1 / fd, rtol=1e-4)
    # Odd slope, even gain.
    assert_allclose(rate_noise_gain_rad_s_per_hz(op, -w), 1 / fd, rtol=1e-4)


@pytest.mark.parametrize(
    ("op", "rates"),
    [
        (MISMATCHED, [10.0, 100.0, 1e3, 1e4]),
        (MATCHED[0.0], [0.01, 1.0, 100.0, 1e4]),
    ],
    ids=["0/0", "matched"],
)
def test_noise_gain_matches_perturbed_inversion(op: OperatingPoint, rates: list[float]) -> None:
    """upper_hz + 1e-6 Hz moves the estimate by gain x (1 + split / (f1 + f2)) x 1e-6.

    The gain is exact for an error in the split alone (mean kept, checked at 1e-4 too).
    An error in one frequency also moves the mean, and the closed form works in
    x2 - x1 = (f2 - f1)(f2 + f1): that adds split / (f1 + f2), 0.86% at 0 V / 0 V,
    1e-5 at matching and 1 rad/s (where the brief's plain 1e-4 agreement holds).
    """
    d = 1e-6
    for w in rates:
        sw = coupled_frequencies(op, w)
        lo, hi = float(sw.lower_hz), float(sw.upper_hz)
        gain = float(rate_noise_gain_rad_s_per_hz(op, w))
        base = float(invert_rate(op, lo, hi))
        upper = (float(invert_rate(op, lo, hi + d)) - base) / d
        assert_allclose(upper, gain * (1 + (hi - lo) / (hi + lo)), rtol=1e-4)
        split_only = (float(invert_rate(op, lo - d / 2, hi + d / 2)) - base) / d
        assert_allclose(split_only, gain, rtol=1e-4)
        if op is MATCHED[0.0] and w <= 10:
            assert_allclose(upper, gain, rtol=1e-4)


def _sum_relation_estimate(op: OperatingPoint, lower_hz: float, upper_hz: float) -> float:
    """|Omega| from x1 + x2 = C2(u) / C4 alone: u = (C4 (x1 + x2) - C20) / C21."""
    c, t = op.coefficients, op.time_ref_s
    x_sum = (2 * math.pi * t * lower_hz) ** 2 + (2 * math.pi * t * upper_hz) ** 2
    u = (c.c4 * x_sum - c.c20) / c.c21
    return math.sqrt(max(u, 0.0)) / t


@pytest.mark.parametrize("omega", [0.1, 1.0])
def test_split_beats_sum_at_mode_matching(omega: float) -> None:
    """1 mHz on upper_hz: the split estimate moves ~3.2 mrad/s (1 / 0.313), the sum one > 10."""
    op = MATCHED[0.0]
    sw = coupled_frequencies(op, omega)
    lo, hi = float(sw.lower_hz), float(sw.upper_hz)
    assert_allclose(_sum_relation_estimate(op, lo, hi), omega, rtol=1e-3)  # consistent at rest
    moved_split = float(invert_rate(op, lo, hi + 1e-3)) - omega
    moved_sum = _sum_relation_estimate(op, lo, hi + 1e-3) - omega
    assert_allclose(moved_split, 1e-3 / 0.31283, rtol=1e-3)
    assert 10.0 < moved_sum < 100.0


def test_sum_tolerance_is_honoured() -> None:
    """A pair with the right split but a mean 0.5 Hz off (sum off by 6.7e-5 relative)."""
    op = MISMATCHED
    sw = coupled_frequencies(op, 100.0)
    lo, hi = float(sw.lower_hz) + 0.5, float(sw.upper_hz) + 0.5
    invert_rate(op, lo, hi)  # default tolerance 1e-3: accepted
    with pytest.raises(InversionError, match="sum relation"):
        invert_rate(op, lo, hi, sum_tolerance=1e-5)
    # Accepted at 1e-4; the mean shift moves the estimate (x2 - x1 carries f1 + f2): 0.2%.
    assert_allclose(invert_rate(op, lo, hi, sum_tolerance=1e-4), 100.0, rtol=5e-3)
    for bad in (0.0, -1e-3, float("nan")):
        with pytest.raises(ParameterError, match="sum_tolerance"):
            invert_rate(op, lo, hi, sum_tolerance=bad)


def test_rest_pair_inverts_on_a_bias_grid() -> None:
    """Whatever the bias, the model's own rest pair is accepted (it failed for 56 of 121)."""
    volts = np.linspace(0.0, 25.0, 11)
    for vd in volts:
        for vs in volts:
            op = OperatingPoint(DEVICE, vdc_drive=float(vd), vdc_sense=float(vs))
            sw = coupled_frequencies(op, 0.0)
            rate, valid = invert_rate_unchecked(op, sw.lower_hz, sw.upper_hz)
            assert valid, (vd, vs)
            k = float(coupled_frequencies(op, 1.0).split_hz - sw.split_hz)  # Hz / (rad/s)^2
            assert float(rate) ** 2 <= 4 * np.spacing(float(sw.upper_hz)) / k


def _zero(op: OperatingPoint) -> tuple[float, float]:
    sw = coupled_frequencies(op, 0.0)
    return float(sw.lower_hz), float(sw.upper_hz)


@pytest.mark.parametrize(
    ("lower", "upper", "shown"),
    [
        (float("nan"), 15000.0, "nan"),
        (15000.0, float("inf"), "inf"),
        (-14890.0, 15148.0, "-14890"),
        (0.0, 15148.0, "0.0"),
        (15148.0, 14890.0, "14890"),
        (1000.0, 1001.0, "1001"),
    ],
    ids=["nan", "inf", "negative", "zero", "upper_below_lower", "violates_sum"],
)
def test_inversion_error_names_the_values(lower: float, upper: float, shown: str) -> None:
    with pytest.raises(InversionError) as info:
        invert_rate(MISMATCHED, lower, upper)
    assert isinstance(info.value, ValueError)
    assert shown in str(info.value)
    assert "allowed" in str(info.value)
    _, valid = invert_rate_unchecked(MISMATCHED, lower, upper)
    assert not np.any(valid)


def test_split_below_zero_rate_split_is_refused() -> None:
    lo, hi = _zero(MISMATCHED)
    for shrink in (0.5, 5.0):
        with pytest.raises(InversionError) as info:
            invert_rate(MISMATCHED, lo + shrink, hi - shrink)
        msg = str(info.value)
        assert f"{lo + shrink:.9g}" in msg and f"{hi - shrink:.9g}" in msg
        assert "split" in msg and "vdc_drive=0 V" in msg


def test_whirl_minus_one_flips_sign() -> None:
    for op in (MISMATCHED, MATCHED[0.0]):
        sw = coupled_frequencies(op, [5.0, 500.0])
        pos = invert_rate(op, sw.lower_hz, sw.upper_hz, 1)
        neg = invert_rate(op, sw.lower_hz, sw.upper_hz, -1)
        assert_allclose(pos, [5.0, 500.0], rtol=1e-9)
        assert_allclose(neg, -pos, rtol=0)
    with pytest.raises(InversionError, match="whirl"):
        invert_rate(MISMATCHED, 14890.0, 15148.0, 2)


def _closed_form_match_voltage(device: DeviceParameters, vdc_sense: float) -> float:
    """Drive bias from the single-mode cubic: k_eff / k = (1 - 3u) / (1 - u), u(1-u)^2 = r."""
    op = OperatingPoint(device, vdc_sense=vdc_sense)
    s, d = op.sense, op.drive
    target = s.stiffness[0, 0] / s.mass[0, 0]  # omega^2 to reach, nondimensional
    rho = target * d.mass[0, 0] / d.stiffness_elastic[0, 0]
    u = (1 - rho) / (3 - rho)
    r = u * (1 - u) ** 2
    area = device.permittivity * device.electrode_area
    return math.sqrt(2 * device.gap**3 * r / (d.compliance_m_per_n * area))


@pytest.mark.parametrize("vdc_sense", [0.0, 5.0, 20.0])
def test_match_drive_voltage(vdc_sense: float) -> None:
    vd = match_drive_voltage(DEVICE, vdc_sense)
    op = OperatingPoint(DEVICE, vdc_drive=vd, vdc_sense=vdc_sense)
    assert_allclose(
        op.uncoupled_frequencies_hz("drive")[0], op.uncoupled_frequencies_hz("sense")[0], rtol=1e-9
    )
    assert_allclose(vd, _closed_form_match_voltage(DEVICE, vdc_sense), rtol=1e-9)
    # Matched operating point from the convenience constructor is the same.
    assert_allclose(mode_matched_point(DEVICE, vdc_sense=vdc_sense).vdc_drive, vd, rtol=0)


def test_match_sense_voltage_impossible_and_possible() -> None:
    """Bias only lowers a frequency; sense is already the lower one at vdc_drive = 0."""
    with pytest.raises(ParameterError) as info:
        match_sense_voltage(DEVICE, 0.0)
    assert "vdc_drive=0 V" in str(info.value) and "allowed" in str(info.value)
    # A strong drive bias pulls drive below sense: now the sense bias can match it.
    vs = match_sense_voltage(DEVICE, 25.0)
    op = OperatingPoint(DEVICE, vdc_drive=25.0, vdc_sense=vs)
    assert_allclose(
        op.uncoupled_frequencies_hz("sense")[0], op.uncoupled_frequencies_hz("drive")[0], rtol=1e-9
    )
    with pytest.raises(ParameterError):
        mode_matched_point(DEVICE)
    with pytest.raises(ParameterError):
        mode_matched_point(DEVICE, vdc_sense=0.0, vdc_drive=0.0)
