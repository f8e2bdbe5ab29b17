"""Frequencies of the spinning gyroscope: closed form vs eigenvalues, Eq. (7), whirl, damping.

Independent paths: the closed form (``coupled_frequencies``) against the core's state-space
eigenvalues and against eigenvalues of a quadratic eigenproblem assembled here from the
operating point's matrices; Eq. (7) residuals from the coefficients as printed; the
mode-matched slope against G / (2 pi sqrt(m_p m_q)); instability edges against the roots
of k - Omega^2 a; damping against the single-degree-of-freedom formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.linalg import eig

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    all_coupled_frequencies_hz,
    coupled_frequencies,
    damped_eigenvalues,
    instability_region,
    mode_matched_point,
    split_slope_hz_per_rad_s,
    stable_mask,
    whirl_sign,
    whirl_sign_from_eigenvectors,
)

DEVICE = DeviceParameters()
RATES = np.array([0.0, 0.01, 1.0, 35.0, 1e3, 1e4, 5e4, 9e4, 2e5])


def _points() -> dict[str, OperatingPoint]:
    return {
        "0/0": OperatingPoint(DEVICE),
        "10/5": OperatingPoint(DEVICE, vdc_drive=10.0, vdc_sense=5.0),
        "matched": mode_matched_point(DEVICE, vdc_sense=0.0),
    }


POINTS = _points()


def _quadratic_eigs(op: OperatingPoint, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of (s^2 M + s (C + Omega Gy) + K(Omega)) x = 0, own linearisation, 1/s.

    C is the operating point's modal damping (zero unless a quality factor is set).
    """
    s, d, n = op.sense, op.drive, op.n_modes
    wh = omega * op.time_ref_s
    m = np.zeros((2 * n, 2 * n))
    k = np.zeros((2 * n, 2 * n))
    gy = np.zeros((2 * n, 2 * n))
    m[:n, :n], m[n:, n:] = s.mass, d.mass
    k[:n, :n] = s.stiffness - wh**2 * s.centrifugal
    k[n:, n:] = d.stiffness - wh**2 * d.centrifugal
    gy[:n, n:] = -wh * op.gyroscopic
    gy[n:, :n] = wh * op.gyroscopic.T
    gy[:n, :n], gy[n:, n:] = op.damping
    z, eye = np.zeros_like(m), np.eye(2 * n)
    # Companion form A x = s B x with x = (q, s q).
    a = np.block([[z, eye], [-k, -gy]])
    b = np.block([[eye, z], [z, m]])
    vals, vecs = eig(a, b)
    return vals / op.time_ref_s, vecs[: 2 * n]


@pytest.mark.parametrize("name", list(POINTS))
def test_frequencies_are_even_in_omega(name: str) -> None:
    op = POINTS[name]
    pos, neg = coupled_frequencies(op, RATES), coupled_frequencies(op, -RATES)
    assert_array_equal(pos.lower_hz, neg.lower_hz)
    assert_array_equal(pos.upper_hz, neg.upper_hz)
    op3 = OperatingPoint(op.device, op.vdc_drive, op.vdc_sense, n_modes=3)
    r = RATES[RATES < 9e4]
    assert_allclose(
        all_coupled_frequencies_hz(op3, r), all_coupled_frequencies_hz(op3, -r), rtol=1e-12
    )


@pytest.mark.parametrize("name", list(POINTS))
def test_closed_form_equals_eigenvalue_path(name: str) -> None:
    """n = 1: closed form vs state-space eigenvalues vs own quadratic eigenproblem, 1e-9."""
    op = POINTS[name]
    stable = RATES[stable_mask(op, RATES)]
    sw = coupled_frequencies(op, stable)
    ev = all_coupled_frequencies_hz(op, stable)
    assert_allclose(sw.lower_hz, ev[:, 0], rtol=1e-9)
    assert_allclose(sw.upper_hz, ev[:, 1], rtol=1e-9)
    for i, w in enumerate(stable):
        vals, _ = _quadratic_eigs(op, w)
        f = np.sort(vals.imag[vals.imag > 0]) / (2 * math.pi)
        assert_allclose([sw.lower_hz[i], sw.upper_hz[i]], f, rtol=1e-9)


def test_closed_form_inside_instability_region_matches_eigenvalues() -> None:
    """Inside the divergence band the closed form reports |Im s| / 2 pi, as the eigenvalues do."""
    op = POINTS["0/0"]
    lo, hi = instability_region(op)[0]
    w = np.linspace(lo, hi, 7)[1:-1]
    sw = coupled_frequencies(op, w)
    assert not np.any(sw.stable)
    ev = all_coupled_frequencies_hz(op, w)
    scale = sw.upper_hz.max()
    assert_allclose(sw.lower_hz, ev[:, 0], atol=1e-9 * scale)
    assert_allclose(sw.upper_hz, ev[:, 1], rtol=1e-9)
    assert_allclose(sw.lower_hz, 0.0, atol=1e-9 * scale)  # divergence, not flutter


@pytest.mark.parametrize("name", list(POINTS))
def test_eq7_coefficients(name: str) -> None:
    """C4 x^2 - C2 x + E = 0 with E = E4 Omega^4 + E2 Omega^2 + E0 as printed; Vieta too."""
    op = POINTS[name]
    c, t = op.coefficients, op.time_ref_s
    w = RATES[stable_mask(op, RATES)]
    sw = coupled_frequencies(op, w)
    u = (w * t) ** 2
    c2 = c.c20 + c.c21 * u
    e = c.e4 * u**2 + c.e2_coef * u + c.e0
    for f in (sw.lower_hz, sw.upper_hz):
        x = (2 * math.pi * t * f) ** 2
        residual = c.c4 * x**2 - c2 * x + e
        assert_allclose(residual / (c2 * x), 0.0, atol=1e-12)
    x1 = (2 * math.pi * t * sw.lower_hz) ** 2
    x2 = (2 * math.pi * t * sw.upper_hz) ** 2
    assert_allclose(x1 + x2, c2 / c.c4, rtol=1e-13)
    assert_allclose(x1 * x2, e / c.c4, rtol=1e-12)
    # The same coefficients from the physical constants of the notes: C2 = m_p k_q(u) + ...
    k_p, k_q = c.k_p - u * c.a_p, c.k_q - u * c.a_q
    assert_allclose(c2, c.m_p * k_q + c.m_q * k_p + u * c.g**2, rtol=1e-14)
    assert_allclose(e, k_p * k_q, rtol=1e-12, atol=1e-14 * c.e0)
    # Determinant of the 2x2 dynamic matrix at s = i omega vanishes.
    for f in (sw.lower_hz, sw.upper_hz):
        s = 2j * math.pi * t * f
        det = (c.m_p * s**2 + k_p) * (c.m_q * s**2 + k_q) + u * c.g**2 * s**2
        assert_allclose(np.abs(det) / np.abs(c.m_p * s**2 * k_q), 0.0, atol=1e-12)


def test_split_is_quadratic_at_small_rates_when_mismatched() -> None:
    """0 V / 0 V: split - split0 = K Omega^2 for small rates; fitted exponent 2 +/- 1e-3."""
    op = POINTS["0/0"]
    w = np.logspace(-1, 1, 9)
    s0 = float(coupled_frequencies(op, 0.0).split_hz)
    ds = coupled_frequencies(op, w).split_hz - s0
    assert np.all(ds > 0)
    assert_allclose(np.polyfit(np.log(w), np.log(ds), 1)[0], 2.0, atol=1e-3)
    # Zero sensitivity at rest: the split slope is proportional to Omega.
    slope = split_slope_hz_per_rad_s(op, w)
    assert_allclose(slope / w, slope[0] / w[0], rtol=1e-4)
    assert_allclose(slope, 2 * ds / w, rtol=1e-4)


@pytest.mark.parametrize("vdc_sense", [0.0, 5.0])
def test_split_is_linear_when_mode_matched(vdc_sense: float) -> None:
    """Matched: split / |Omega| is constant, ~0.313 Hz per rad/s = G / (2 pi sqrt(m_p m_q))."""
    op = mode_matched_point(DEVICE, vdc_sense=vdc_sense)
    c = op.coefficients
    w = np.array([0.01, 0.1, 1.0, 10.0])
    ratio = coupled_frequencies(op, w).split_hz / w
    analytic = c.g / (2 * math.pi * math.sqrt(c.m_p * c.m_q))
    assert_allclose(ratio, analytic, rtol=1e-6)
    assert_allclose(ratio, 0.3128, rtol=1e-3)
    # Negative rates give the same split (even in Omega).
    assert_allclose(coupled_frequencies(op, -w).split_hz / w, analytic, rtol=1e-6)
    # A point mass has G = 2 m: 1/pi Hz per rad/s. The body's rotary terms pull it 2% below.
    assert 0.95 / math.pi < analytic < 1 / math.pi


def _whirl_from_own_eigs(op: OperatingPoint, omega: float) -> int:
    """Whirl of the lowest positive-frequency mode: sign of Im(Y conj Z) at the COM."""
    vals, vecs = _quadratic_eigs(op, omega)
    pos = np.flatnonzero(vals.imag > 0)
    j = pos[np.argmin(vals.imag[pos])]
    n = op.n_modes
    y = op.sense.com_factor @ vecs[:n, j]
    z = op.drive.com_factor @ vecs[n:, j]
    return int(np.sign(np.imag(y * np.conj(z))))


@pytest.mark.parametrize("n_modes", [1, 3])
@pytest.mark.parametrize("name", ["0/0", "matched"])
def test_whirl_sign_from_eigenvectors(name: str, n_modes: int) -> None:
    """Lower mode whirls with the spin (forward, like a point mass in the rotating frame)."""
    base = POINTS[name]
    op = OperatingPoint(base.device, base.vdc_drive, base.vdc_sense, n_modes=n_modes)
    w = np.array([-3e4, -100.0, -1.0, -0.01, 0.01, 1.0, 100.0, 3e4])
    closed = whirl_sign(op, w)
    from_vecs = whirl_sign_from_eigenvectors(op, w)
    assert_array_equal(closed, np.sign(w).astype(np.int8))
    assert_array_equal(from_vecs, closed)
    assert_array_equal([_whirl_from_own_eigs(op, x) for x in w], closed)
    assert whirl_sign(op, 0.0) == 0


def test_whirl_sign_of_the_single_mode_eigenvector_closed_form() -> None:
    """n = 1: q/p = -i (k_p - m_p x1) / (omega Omega G), and k_p - m_p x1 > 0 (lower branch)."""
    op = POINTS["10/5"]
    c, t = op.coefficients, op.time_ref_s
    for w in (-50.0, 2.0, 5e3):
        u = (w * t) ** 2
        x1 = (2 * math.pi * t * float(coupled_frequencies(op, w).lower_hz)) ** 2
        assert c.k_p - u * c.a_p - c.m_p * x1 > 0
        q_over_p = -1j * (c.k_p - u * c.a_p - c.m_p * x1) / (math.sqrt(x1) * w * t * c.g)
        y, z = op.sense.com_factor[0], op.drive.com_factor[0] * q_over_p
        assert int(np.sign(np.imag(y * np.conj(z)))) == int(whirl_sign(op, w))


@pytest.mark.parametrize("name", ["0/0", "10/5"])
def test_n_mode_convergence(name: str) -> None:
    """|f(n+1) - f(n)| shrinks with n (n = 1..5) for the coupled lower and upper frequencies.

    At 0 V and low rates the first mode pair is already exact (higher modes are orthogonal
    and uncoupled), so the differences there are round-off: they must stay below 1e-6 Hz.
    """
    base = POINTS[name]
    rates = np.array([0.0, 10.0, 1e3, 1e4, 5e4])
    f = np.stack(
        [
            all_coupled_frequencies_hz(
                OperatingPoint(DEVICE, base.vdc_drive, base.vdc_sense, n_modes=n), rates
            )[:, :2]
            for n in range(1, 7)
        ]
    )
    diffs = np.abs(np.diff(f, axis=0))  # (5, rates, 2)
    big = diffs[0] > 1e-6
    assert np.any(big)
    for i, j in zip(*np.nonzero(big), strict=True):
        assert np.all(np.diff(diffs[:, i, j]) < 0), diffs[:, i, j]
        assert diffs[-1, i, j] < diffs[0, i, j] / 100
    assert np.all(diffs[:, ~big] < 1e-6)
    # Ritz: more modes never raise a frequency (upper bound property, checked at rest).
    assert np.all(np.diff(f[:, 0, :], axis=0) <= 1e-9 * f[0, 0, :])


@pytest.mark.parametrize("name", list(POINTS))
def test_instability_region_edges(name: str) -> None:
    """Edges are the rates where k_p - Omega^2 a_p and k_q - Omega^2 a_q change sign."""
    op = POINTS[name]
    c, t = op.coefficients, op.time_ref_s
    edges = sorted([math.sqrt(c.k_p / c.a_p) / t, math.sqrt(c.k_q / c.a_q) / t])
    region = instability_region(op)
    assert len(region) == 1
    assert_allclose(region[0], edges, rtol=1e-10)
    for edge in edges:
        below, above = stable_mask(op, [edge * (1 - 1e-7), edge * (1 + 1e-7)])
        assert below != above
    inside = np.linspace(edges[0], edges[1], 5)[1:-1]
    outside = np.array([0.0, 1.0, 0.99 * edges[0], 1.01 * edges[1], 3 * edges[1]])
    assert not np.any(stable_mask(op, inside)) and not np.any(stable_mask(op, -inside))
    assert np.all(stable_mask(op, outside))
    assert np.all(coupled_frequencies(op, outside).stable)


def test_stable_mask_agrees_with_eigenvalue_real_parts() -> None:
    """Own eigenvalues: Re s > 0 exactly where stable_mask is False (grid to 3e5 rad/s)."""
    op = POINTS["10/5"]
    w = np.concatenate([np.linspace(0, 3e5, 61), np.linspace(9.3e4, 9.7e4, 41)])
    growth = np.array([_quadratic_eigs(op, x)[0].real.max() for x in w])
    freq = 2 * math.pi * coupled_frequencies(op, w).upper_hz
    assert_array_equal(stable_mask(op, w), growth < 1e-8 * freq)


@pytest.mark.parametrize("quality_factor", [20.0, 1e3])
@pytest.mark.parametrize("n_modes", [1, 3])
def test_damping_at_rest(quality_factor: float, n_modes: int) -> None:
    """Omega = 0, V = 0: s = -omega / 2Q +/- i omega sqrt(1 - 1/4Q^2) for every mode."""
    undamped = OperatingPoint(DEVICE, n_modes=n_modes)
    op = OperatingPoint(DEVICE, n_modes=n_modes, quality_factor=quality_factor)
    omega = (
        2
        * math.pi
        * np.sort(
            np.concatenate(
                [
                    undamped.uncoupled_frequencies_hz("sense"),
                    undamped.uncoupled_frequencies_hz("drive"),
                ]
            )
        )
    )
    s = damped_eigenvalues(op, 0.0)[0]
    s = s[s.imag > 0]
    q = quality_factor
    assert_allclose(-s.real, omega / (2 * q), rtol=1e-9)
    assert_allclose(s.imag, omega * math.sqrt(1 - 1 / (4 * q * q)), rtol=1e-9)
    # Spinning: every mode still decays, and the own eigenproblem agrees with the core's.
    for w in (100.0, 1e4):
        core = damped_eigenvalues(op, w)[0]
        own = _quadratic_eigs(op, w)[0]
        assert np.all(core.real < 0)
        own = own[np.argsort(own.imag)]
        assert_allclose(own, core[np.argsort(core.imag)], rtol=1e-9)


def test_undamped_limit() -> None:
    """Q -> inf: damped eigenvalues approach coupled_frequencies; Q = inf has Re s = 0."""
    w = np.array([0.0, 1.0, 100.0, 1e4])
    op = POINTS["10/5"]
    sw = coupled_frequencies(op, w)
    for q in (1e9, math.inf):
        s = damped_eigenvalues(OperatingPoint(DEVICE, 10.0, 5.0, quality_factor=q), w)
        f = np.sort(s.imag, axis=1)[:, 2:] / (2 * math.pi)
        assert_allclose(f[:, 0], sw.lower_hz, rtol=1e-9)
        assert_allclose(f[:, 1], sw.upper_hz, rtol=1e-9)
        assert np.all(np.abs(s.real) <= max(1e-9, 1 / q) * np.abs(s))
