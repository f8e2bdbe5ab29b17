"""Independent finite-element cross-check of the exact modes, statics and bias softening.

Nothing here calls the core's mode code: the beam is meshed with Euler-Bernoulli
Hermite-cubic elements (consistent mass and stiffness, clamped at x = 0) and the end
body is attached through the tip DOFs (w_L, theta_L). Its centre of mass sits a distance
e beyond the tip, so its mass matrix in (w_L, theta_L) is

    M [[1, e], [e, e^2]] + J [[0, 0], [0, 1]],

with J = J33 for sense (bending in v, E I = E b a^3 / 12) and J = J22 for drive
(bending in w, E I = E a b^3 / 12).

The FE works nondimensionally (x in units of L, mass in rho a b L, stiffness in E I / L^3):
in SI units the stiffness matrix has a condition number near 1e16 and eigh loses the
lowest eigenvalue to round-off. The eigenproblem is solved in its inverse form
M u = mu K u (mu = 1 / omega^2), whose largest eigenvalues are well conditioned.
Measured agreement at 40 elements: first modes ~1e-10, second modes ~1e-8 relative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import eig, eigh
from scipy.optimize import brentq, minimize_scalar

from cberb_ros.model import (
    DeviceParameters,
    Direction,
    OperatingPoint,
    all_coupled_frequencies_hz,
    coupled_frequencies,
    exact_compliance,
    exact_pull_in_voltage,
    instability_region,
    natural_frequencies_hz,
    whirl_sign,
)

N_ELEMENTS = 40
# The brief's bound, and the bound this FE actually meets (both are asserted).
BRIEF_RTOL = 1e-3
FE_RTOL = 1e-7

GEOMETRIES = {
    "table1": {},
    # DeviceParameters refuses e = 0 (every field must be positive); 1 nm is e -> 0.
    "e_to_zero": {"eccentricity": 1e-9},
    "e_is_body_length": {"eccentricity": 100e-6},
    "narrow_body": {"body_width": 100e-6},
    "wide_body": {"body_width": 300e-6, "body_thickness": 20e-6},
    # a != b makes the sense and drive section stiffnesses differ.
    "rect_section": {"beam_width": 8e-6, "beam_thickness": 12e-6},
}


def _assemble(element: np.ndarray, n_el: int) -> np.ndarray:
    """Assemble equal 4x4 Hermite elements on [0, 1] and clamp w(0) = theta(0) = 0."""
    nd = 2 * (n_el + 1)
    out = np.zeros((nd, nd))
    for i in range(n_el):
        s = slice(2 * i, 2 * i + 4)
        out[s, s] += element
    return out[2:, 2:]


def hermite_matrices(n_el: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clamped (stiffness int w''^2, mass int w^2, rotary int w'^2), unit coefficients."""
    h = 1.0 / n_el
    ke = np.array(
        [
            [12, 6 * h, -12, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12, -6 * h, 12, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )
    me = np.array(
        [
            [156, 22 * h, 54, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54, 13 * h, 156, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )
    mr = np.array(
        [
            [36, 3 * h, -36, 3 * h],
            [3 * h, 4 * h * h, -3 * h, -h * h],
            [-36, -3 * h, 36, -3 * h],
            [3 * h, -h * h, -3 * h, 4 * h * h],
        ]
    )
    return (
        _assemble(ke / h**3, n_el),
        _assemble(me * h / 420, n_el),
        _assemble(mr / (30 * h), n_el),
    )


class FEModel:
    """Nondimensional FE model of one bending direction."""

    def __init__(
        self,
        device: DeviceParameters,
        direction: str,
        n_el: int = N_ELEMENTS,
        rotary_inertia: bool = False,
    ) -> None:
        a, b, length = device.beam_width, device.beam_thickness, device.beam_length
        self.area_moment = b * a**3 / 12 if direction == "sense" else a * b**3 / 12
        self.ei = device.youngs_modulus * self.area_moment
        m_line = device.density * a * b
        self.length = length
        self.freq_scale_hz = math.sqrt(self.ei / (m_line * length**4)) / (2 * math.pi)
        mass = device.density * device.body_length * device.body_width * device.body_thickness
        lm, am, bm = device.body_length, device.body_width, device.body_thickness
        j22 = mass * (lm**2 + bm**2) / 12
        j33 = mass * (lm**2 + am**2) / 12
        jbody = j33 if direction == "sense" else j22
        mh = mass / (m_line * length)
        self.eh = device.eccentricity / length
        jh = jbody / (m_line * length**3)
        rot = device.density * self.area_moment / (m_line * length**2) if rotary_inertia else 0.0

        self.k, mt, mr = hermite_matrices(n_el)
        self.m = mt + rot * mr
        self.m[-2:, -2:] += mh * np.array([[1.0, self.eh], [self.eh, self.eh**2]])
        self.m[-1, -1] += jh
        # Centre-of-mass displacement (in units of L) per DOF: w_L + e theta_L.
        self.com = np.zeros(self.k.shape[0])
        self.com[-2:] = [1.0, self.eh]

    def compliance_m_per_n(self) -> float:
        """COM displacement per unit COM force, m/N."""
        return float(self.com @ np.linalg.solve(self.k, self.com)) * self.length**3 / self.ei

    def frequencies_hz(self, n: int = 2, com_spring_n_per_m: float = 0.0) -> np.ndarray:
        """Lowest n frequencies, Hz, with an optional (negative) spring at the COM."""
        k = self.k - com_spring_n_per_m * self.length**3 / self.ei * np.outer(self.com, self.com)
        mu = eigh(self.m, k, eigvals_only=True)[::-1][:n]
        return self.freq_scale_hz / np.sqrt(mu)


DEVICE = DeviceParameters()


def _device(name: str) -> DeviceParameters:
    return DeviceParameters().with_overrides(GEOMETRIES[name])


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_exact_frequencies_match_fe(geometry: str, direction: str) -> None:
    """First two exact modes vs FE: within 0.1% (brief) and 1e-7 (measured ~1e-10 / 1e-8)."""
    device = _device(geometry)
    fe = FEModel(device, direction).frequencies_hz(2)
    exact = natural_frequencies_hz(device, Direction(direction), 2)
    assert_allclose(exact, fe, rtol=BRIEF_RTOL)
    assert_allclose(exact, fe, rtol=FE_RTOL)


def test_fe_converges_from_above_at_h4() -> None:
    """Sanity of the FE itself: Rayleigh-Ritz upper bound, error ratio ~16 per halving."""
    device = DeviceParameters()
    exact = natural_frequencies_hz(device, Direction.SENSE, 2)
    err = [FEModel(device, "sense", n).frequencies_hz(2)[1] / exact[1] - 1 for n in (5, 10)]
    assert err[0] > 0 and err[1] > 0
    assert_allclose(err[0] / err[1], 16.0, rtol=0.1)


def test_sense_and_drive_differ_in_the_right_direction() -> None:
    """Table 1 has a = b, so only J33 > J22 separates them: sense is the lower one."""
    device = DeviceParameters()
    fs = FEModel(device, "sense").frequencies_hz(1)[0]
    fd = FEModel(device, "drive").frequencies_hz(1)[0]
    assert fs < fd
    assert_allclose(natural_frequencies_hz(device, Direction.SENSE, 1)[0], fs, rtol=FE_RTOL)
    assert_allclose(natural_frequencies_hz(device, Direction.DRIVE, 1)[0], fd, rtol=FE_RTOL)


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", ["table1", "e_is_body_length", "rect_section"])
def test_compliance_matches_fe(geometry: str, direction: str) -> None:
    """Hermite cubics are nodally exact for tip loads: 8 elements suffice; 1e-12 (seen 1e-15)."""
    device = _device(geometry)
    fe = FEModel(device, direction, n_el=8)
    assert_allclose(exact_compliance(device, fe.ei), fe.compliance_m_per_n(), rtol=1e-12)


def _fe_pull_in(device: DeviceParameters, fe: FEModel) -> float:
    """Pull-in as the maximum voltage along the FE equilibrium path V(d), numerically."""
    c = fe.compliance_m_per_n()
    k_area = device.permittivity * device.electrode_area
    g = device.gap

    def neg_v2(d: float) -> float:
        return -2 * d * (g - d) ** 2 / (c * k_area)

    res = minimize_scalar(neg_v2, bounds=(0.0, g), method="bounded", options={"xatol": 1e-15})
    assert_allclose(res.x, g / 3, rtol=1e-5)  # the classic one-third-gap instability
    return math.sqrt(-res.fun)


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", ["table1", "rect_section"])
def test_pull_in_matches_fe(geometry: str, direction: str) -> None:
    """Exact pull-in vs FE equilibrium path maximum: 1e-9; the 8-mode model within 1e-6."""
    device = _device(geometry)
    fe = FEModel(device, direction, n_el=8)
    v_fe = _fe_pull_in(device, fe)
    assert_allclose(exact_pull_in_voltage(device, direction), v_fe, rtol=1e-9)
    dm = getattr(OperatingPoint(device, n_modes=8), direction)
    assert_allclose(dm.pull_in_v, v_fe, rtol=1e-6)
    assert dm.pull_in_v >= v_fe  # Galerkin is stiffer: pull-in from above


def test_pull_in_table1_value() -> None:
    """Table 1 as printed: exact pull-in 34.3042 V (both directions, a = b)."""
    device = DeviceParameters()
    v_fe = _fe_pull_in(device, FEModel(device, "sense", n_el=8))
    assert_allclose(v_fe, 34.30422763733, rtol=1e-9)


def _fe_com_spring(device: DeviceParameters, fe: FEModel, vdc: float) -> float:
    """Electrostatic negative stiffness (N/m) at the FE static equilibrium under vdc."""
    c = fe.compliance_m_per_n()
    k_area = device.permittivity * device.electrode_area
    g = device.gap

    def residual(d: float) -> float:
        return d - c * k_area * vdc**2 / (2 * (g - d) ** 2)

    d = brentq(residual, 0.0, g / 3, xtol=1e-20, rtol=1e-15)
    return k_area * vdc**2 / (g - d) ** 3


def _fe_biased_frequencies(device: DeviceParameters, fe: FEModel, vdc: float) -> np.ndarray:
    """FE frequencies linearised at the FE static equilibrium under bias vdc."""
    return fe.frequencies_hz(2, com_spring_n_per_m=_fe_com_spring(device, fe, vdc))


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", ["table1", "rect_section"])
@pytest.mark.parametrize("bias", ["20V", "0.9Vpi"])
def test_biased_frequencies_match_fe(geometry: str, direction: str, bias: str) -> None:
    """4-mode Galerkin with electrostatic softening vs FE (beam rotary inertia in both).

    Brief: 0.1%. Measured: mode 1 5e-9 (20 V) and 1e-7 (0.9 V_pi) relative, mode 2 ~1e-8.
    """
    device = _device(geometry)
    vdc = 20.0 if bias == "20V" else 0.9 * exact_pull_in_voltage(device, direction)
    fe = FEModel(device, direction, rotary_inertia=True)
    f_fe = _fe_biased_frequencies(device, fe, vdc)
    vd, vs = (0.0, vdc) if direction == "sense" else (vdc, 0.0)
    f_op = OperatingPoint(device, vd, vs, n_modes=4).uncoupled_frequencies_hz(direction)[:2]
    assert_allclose(f_op, f_fe, rtol=BRIEF_RTOL)
    assert_allclose(f_op, f_fe, rtol=1e-6)
    # Softening really happened (2% to 15% here), far more than the tolerance.
    assert f_fe[0] < 0.98 * fe.frequencies_hz(1)[0]


@pytest.mark.parametrize("direction", ["sense", "drive"])
def test_rotary_inertia_switch_matches_fe(direction: str) -> None:
    """Unbiased 4-mode model with and without beam rotary inertia vs the matching FE."""
    device = DeviceParameters()
    for rotary in (False, True):
        op = OperatingPoint(device, n_modes=4, beam_rotary_inertia=rotary)
        f_fe = FEModel(device, direction, rotary_inertia=rotary).frequencies_hz(2)
        assert_allclose(op.uncoupled_frequencies_hz(direction)[0], f_fe[0], rtol=1e-7)
        assert_allclose(op.uncoupled_frequencies_hz(direction)[1], f_fe[1], rtol=1e-4)


# Spinning FE: both bending directions, Coriolis and centrifugal terms, built from the
# rotating-frame kinetic energy. Beam: 1/2 m [(v_t - Omega w)^2 + (w_t + Omega v)^2]
# plus section rotary inertia; end body: the same for its centre of mass
# (v_c = v_L + e v'_L) and, for its attitude (beta = v'_L about axis 3, gamma = -w'_L
# about axis 2, body frame = Rz(beta) Ry(gamma)), to second order
#   J33 beta_t^2 / 2 + J22 gamma_t^2 / 2 + Omega^2 [(J22 - J11) beta^2 + (J33 - J11) gamma^2] / 2
#   + Omega [(J33 - J11) gamma beta_t - J22 beta gamma_t].
# A Lagrangian term q_t^T B q gives the gyroscopic matrix B - B^T.


class SpinningFE:
    """Nondimensional (mass rho a b L, stiffness E I_drive / L^3) spinning FE, DOFs [v; w]."""

    def __init__(
        self,
        device: DeviceParameters,
        vdc_drive: float = 0.0,
        vdc_sense: float = 0.0,
        n_el: int = 12,
    ) -> None:
        sense = FEModel(device, "sense", n_el)
        drive = FEModel(device, "drive", n_el)
        length, a, b = device.beam_length, device.beam_width, device.beam_thickness
        m_ref = device.density * a * b * length
        k_ref = drive.ei / length**3
        self.time_ref_s = math.sqrt(m_ref / k_ref)
        n = sense.k.shape[0]
        self.n = n
        _, mt, mr = hermite_matrices(n_el)
        mass = device.density * device.body_length * device.body_width * device.body_thickness
        lm, am, bm = device.body_length, device.body_width, device.body_thickness
        j11 = mass * (am**2 + bm**2) / 12 / (m_ref * length**2)
        j22 = mass * (lm**2 + bm**2) / 12 / (m_ref * length**2)
        j33 = mass * (lm**2 + am**2) / 12 / (m_ref * length**2)
        mh = mass / m_ref
        rs = device.density * sense.area_moment / (m_ref * length)
        rd = device.density * drive.area_moment / (m_ref * length)
        c = sense.com
        cc = np.outer(c, c)
        tt = np.zeros((n, n))
        tt[-1, -1] = 1.0
        z = np.zeros((n, n))
        self.m = np.block(
            [[mt + rs * mr + mh * cc + j33 * tt, z], [z, mt + rd * mr + mh * cc + j22 * tt]]
        )
        self.a = np.block(
            [
                [mt - rs * mr + mh * cc + (j22 - j11) * tt, z],
                [z, mt - rd * mr + mh * cc + (j33 - j11) * tt],
            ]
        )
        g_vw = -(2 * mt + 2 * mh * cc + (j33 + j22 - j11) * tt)
        self.g = np.block([[z, g_vw], [-g_vw.T, z]])
        ks = sense.k * (sense.ei / drive.ei)
        kd = drive.k.copy()
        for k_block, fe, vdc in ((ks, sense, vdc_sense), (kd, drive, vdc_drive)):
            if vdc > 0:
                k_e = _fe_com_spring(device, fe, vdc)
                k_block -= k_e * length**3 / drive.ei * cc
        self.k = np.block([[ks, z], [z, kd]])
        self.com = c

    def eigs(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues s (1/s) and displacement eigenvectors, inverse companion form."""
        wh = omega * self.time_ref_s
        n2 = 2 * self.n
        eye, z = np.eye(n2), np.zeros((n2, n2))
        a = np.block([[z, eye], [-(self.k - wh**2 * self.a), -wh * self.g]])
        b = np.block([[eye, z], [z, self.m]])
        mu, vecs = eig(b, a)  # mu = 1 / s: the slow modes are the large, well-conditioned ones
        return 1 / mu / self.time_ref_s, vecs[:n2]

    def frequencies_hz(self, omega: float) -> np.ndarray:
        s, _ = self.eigs(omega)
        return np.sort(s.imag[s.imag > 0])[:2] / (2 * math.pi)

    def whirl(self, omega: float) -> int:
        s, vecs = self.eigs(omega)
        pos = np.flatnonzero(s.imag > 0)
        j = pos[np.argmin(s.imag[pos])]
        y = self.com @ vecs[: self.n, j]
        z = self.com @ vecs[self.n :, j]
        return int(np.sign(np.imag(y * np.conj(z))))

    def critical_speeds_rad_s(self) -> list[float]:
        """Rates where K - Omega^2 A of a direction turns singular (divergence edges)."""
        out = []
        for sl in (slice(0, self.n), slice(self.n, 2 * self.n)):
            mu = eigh(self.a[sl, sl], self.k[sl, sl], eigvals_only=True)[-1]
            out.append(1 / math.sqrt(mu) / self.time_ref_s)
        return sorted(out)


SPIN_RATES = [0.0, 1.0, 100.0, 1e4, 5e4, 9e4]


@pytest.mark.parametrize(("vdc_drive", "vdc_sense"), [(0.0, 0.0), (10.0, 5.0)])
def test_spinning_fe_matches_reduced_model(vdc_drive: float, vdc_sense: float) -> None:
    """Coupled lower/upper frequencies up to 9e4 rad/s: 8-mode model vs spinning FE.

    Brief-level checks of Coriolis, centrifugal and body-inertia terms by an independent
    assembly. Measured (12-element FE): 8 modes 7e-9, 4 modes 1.4e-7; the paper's single-
    mode model 0.34% on the lower branch (worst at 9e4 rad/s, next to the divergence band),
    1.2e-4 on the upper, and its split at 0 and 30 rad/s to 2e-9 (0 V) and 1.2e-6 (biased).
    """
    fe = SpinningFE(DEVICE, vdc_drive, vdc_sense)
    f_fe = np.array([fe.frequencies_hz(w) for w in SPIN_RATES])
    op8 = OperatingPoint(DEVICE, vdc_drive, vdc_sense, n_modes=8)
    assert_allclose(all_coupled_frequencies_hz(op8, SPIN_RATES)[:, :2], f_fe, rtol=1e-7)
    sw = coupled_frequencies(OperatingPoint(DEVICE, vdc_drive, vdc_sense), SPIN_RATES)
    assert_allclose(sw.lower_hz, f_fe[:, 0], rtol=4e-3)
    assert_allclose(sw.upper_hz, f_fe[:, 1], rtol=2e-4)
    # The split at a robot-scale rate, where the gyroscope is used.
    low = np.array([fe.frequencies_hz(w) for w in (0.0, 30.0)])
    sw_low = coupled_frequencies(OperatingPoint(DEVICE, vdc_drive, vdc_sense), [0.0, 30.0])
    assert_allclose(sw_low.split_hz, low[:, 1] - low[:, 0], rtol=1e-5)


def test_spinning_fe_whirl_sign() -> None:
    """Lower mode whirls with the spin in the FE too (COM motion, Im(Y conj Z))."""
    fe = SpinningFE(DEVICE)
    op = OperatingPoint(DEVICE)
    for w in (-3e4, -10.0, -0.1, 0.1, 10.0, 3e4):
        assert fe.whirl(w) == int(whirl_sign(op, w)) == int(np.sign(w))


@pytest.mark.parametrize(("vdc_drive", "vdc_sense"), [(0.0, 0.0), (10.0, 5.0)])
def test_spinning_fe_divergence_band(vdc_drive: float, vdc_sense: float) -> None:
    """FE critical speeds vs the single-mode instability region (seen 3e-9 and 5.3e-4)."""
    fe = SpinningFE(DEVICE, vdc_drive, vdc_sense)
    edges = fe.critical_speeds_rad_s()
    region = instability_region(OperatingPoint(DEVICE, vdc_drive, vdc_sense))
    assert len(region) == 1
    assert_allclose(region[0], edges, rtol=1e-3)
    # FE diverges between the edges and is stable (Re s ~ 0) just outside.
    mid = 0.5 * (edges[0] + edges[1])
    assert fe.eigs(mid)[0].real.max() > 1.0
    for w in (0.999 * edges[0], 1.001 * edges[1]):
        s = fe.eigs(w)[0]
        assert np.abs(s.real).max() < 1e-6 * np.abs(s).max()


def _fe_modal_mass_at_com_kg(device: DeviceParameters, fe: FEModel, vdc: float = 0.0) -> float:
    """FE first mode's kinetic energy over (omega x_com)^2 / 2: m_line L / (com . v)^2."""
    k = fe.k - _fe_com_spring(device, fe, vdc) * fe.length**3 / fe.ei * np.outer(fe.com, fe.com)
    _, vecs = eigh(fe.m, k)
    v = vecs[:, -1]  # largest mu: lowest frequency
    v = v / math.sqrt(float(v @ fe.m @ v))
    m_line = device.density * device.beam_width * device.beam_thickness
    return m_line * fe.length / float(fe.com @ v) ** 2


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", ["table1", "rect_section", "wide_body"])
def test_modal_mass_at_com_matches_fe(geometry: str, direction: str) -> None:
    """The Brownian formula's modal mass (referred to the body's CoM) against the FE.

    Unbiased, the single-mode model's exact mode is the continuum's (measured ~1e-10);
    biased, the mode shape changes and four assumed modes follow it (measured ~1e-7).
    """
    from cberb_ros.model.sensitivity import modal_mass_at_com_kg

    device = _device(geometry)
    fe = FEModel(device, direction, rotary_inertia=False)
    op = OperatingPoint(device, 0.0, 0.0, beam_rotary_inertia=False)
    assert_allclose(
        modal_mass_at_com_kg(op, direction), _fe_modal_mass_at_com_kg(device, fe), rtol=1e-7
    )
    vdc = 0.8 * exact_pull_in_voltage(device, direction)
    vd, vs = (0.0, vdc) if direction == "sense" else (vdc, 0.0)
    fe_r = FEModel(device, direction, rotary_inertia=True)
    op4 = OperatingPoint(device, vd, vs, n_modes=4)
    assert_allclose(
        modal_mass_at_com_kg(op4, direction), _fe_modal_mass_at_com_kg(device, fe_r, vdc), rtol=1e-5
    )


# Acceleration: inertial load (distributed rho A f on the beam, M f at the body's centre
# of mass), the axial load's geometric stiffness, and the electrode's force, solved on the
# FE mesh by Newton on every DOF (the core reduces the statics to one scalar equation).
# Load sign as in cberb_ros.model.acceleration: the specific force f pushes the structure
# by -rho f per volume.
G0 = 9.80665


def _hermite_slopes(s: np.ndarray, h: float) -> np.ndarray:
    """d/dxi of the four Hermite cubics of an element of length h at local s in [0, 1]."""
    return np.array(
        [
            (-6 * s + 6 * s**2) / h,
            1 - 4 * s + 3 * s**2,
            (6 * s - 6 * s**2) / h,
            -2 * s + 3 * s**2,
        ]
    )


def fe_load_and_geometric(
    device: DeviceParameters, fe: FEModel, n_el: int
) -> tuple[np.ndarray, np.ndarray]:
    """(consistent load per unit lateral f, N; geometric stiffness per unit axial f, nondim).

    Load: int N_i over each element (h/2, h^2/12, h/2, -h^2/12) times -rho A L f, plus
    -M f on the centre-of-mass DOFs. Geometric: int N(xi) N_i' N_j' by three-point Gauss
    in each element (exact: degree 5), N(xi) = -f (rho A L (1 - xi) + M), scaled to
    E I / L^3 units (L^2 / E I), plus the body's -M f e theta_L^2 term (L / E I).
    """
    h = 1.0 / n_el
    m_line = device.density * device.beam_width * device.beam_thickness
    length = fe.length
    m_body = device.density * device.body_length * device.body_width * device.body_thickness
    nd = 2 * (n_el + 1)
    load = np.zeros(nd)
    geo = np.zeros((nd, nd))
    gx, gw = np.polynomial.legendre.leggauss(3)
    s, w = 0.5 * (gx + 1), 0.5 * gw
    for i in range(n_el):
        sl = slice(2 * i, 2 * i + 4)
        load[sl] += np.array([h / 2, h * h / 12, h / 2, -h * h / 12])
        xi = (i + s) * h
        tension = -(m_line * length * (1 - xi) + m_body)
        b = _hermite_slopes(s, h)
        geo[sl, sl] += (b * (w * h * tension)) @ b.T
    load = -(m_line * length * load[2:]) - m_body * fe.com
    geo = geo[2:, 2:] * length**2 / fe.ei
    geo[-1, -1] += -m_body * device.eccentricity * length / fe.ei
    return load, geo


def fe_loaded(
    device: DeviceParameters,
    direction: str,
    vdc: float,
    lateral_m_s2: float,
    axial_m_s2: float,
    n_el: int = 20,
) -> tuple[float, np.ndarray]:
    """(centre-of-mass deflection d in m, lowest two frequencies in Hz) of the FE under load.

    20 elements: the axial load's small change of d (6e-5 of d at 16 g) is a difference of
    two solutions, and K's conditioning grows as n_el^4 (40 elements lose two digits of it).
    """
    fe = FEModel(device, direction, n_el, rotary_inertia=True)
    load, geo = fe_load_and_geometric(device, fe, n_el)
    k_tot = fe.k + axial_m_s2 * geo
    scale = fe.length**3 / fe.ei  # m/N: w [m] = scale K^-1 F [N]
    k_area = device.permittivity * device.electrode_area
    g = device.gap
    b = lateral_m_s2 * load
    u = np.zeros(fe.k.shape[0])  # DOFs in metres (slopes times L)
    for _ in range(50):
        d = float(fe.com @ u)
        force = k_area * vdc**2 / (2 * (g - d) ** 2)
        k_e = k_area * vdc**2 / (g - d) ** 3
        res = k_tot @ u / scale - force * fe.com - b
        jac = k_tot / scale - k_e * np.outer(fe.com, fe.com)
        step = np.linalg.solve(jac, res)
        u = u - step
        if np.max(np.abs(step)) < 1e-22:
            break
    d = float(fe.com @ u)
    k_e = k_area * vdc**2 / (g - d) ** 3
    k_dyn = k_tot - k_e * scale * np.outer(fe.com, fe.com)
    mu = eigh(fe.m, k_dyn, eigvals_only=True)[::-1][:2]
    return d, fe.freq_scale_hz / np.sqrt(mu)


LOADS = {
    "lateral+16g": (16 * G0, 0.0),
    "lateral-16g": (-16 * G0, 0.0),
    "axial+16g": (0.0, 16 * G0),
    "combined-16g": (-16 * G0, -16 * G0),
}


def _core_loaded(device: DeviceParameters, direction: str, vdc: float, load: str, n_modes: int):
    from cberb_ros.model.acceleration import loaded_point

    lateral, axial = LOADS[load]
    vd, vs = (0.0, vdc) if direction == "sense" else (vdc, 0.0)
    f = (axial, lateral, 0.0) if direction == "sense" else (axial, 0.0, lateral)
    lp = loaded_point(OperatingPoint(device, vd, vs, n_modes=n_modes), f)
    return lp.direction(direction), lp.uncoupled_frequencies_hz(direction)


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("geometry", ["table1", "rect_section"])
@pytest.mark.parametrize("load", list(LOADS))
def test_loaded_statics_and_frequencies_match_fe(geometry: str, direction: str, load: str) -> None:
    """Combined electrostatic (0.8 V_pi) and inertial load, 8-mode Galerkin vs FE.

    Measured: the centre of mass's static deflection within 6e-9 relative and its change
    from the unloaded equilibrium within 4e-7 of that change; the first frequency within
    8e-10 and its change within 4e-7 of that change (the changes: 7 % to 16 % of the
    deflection and 0.6 % to 1.4 % of the frequency laterally, 3e-5 to 1e-4 axially).
    """
    from cberb_ros.model.acceleration import loaded_point

    device = _device(geometry)
    vdc = 0.8 * exact_pull_in_voltage(device, direction)
    d_fe, f_fe = fe_loaded(device, direction, vdc, *LOADS[load])
    d0_fe, f0_fe = fe_loaded(device, direction, vdc, 0.0, 0.0)
    ld, f_core = _core_loaded(device, direction, vdc, load, 8)
    vd, vs = (0.0, vdc) if direction == "sense" else (vdc, 0.0)
    zero = loaded_point(OperatingPoint(device, vd, vs, n_modes=8), (0.0, 0.0, 0.0))
    d0 = zero.direction(direction).deflection_m
    f0 = zero.uncoupled_frequencies_hz(direction)[0]
    assert_allclose(ld.deflection_m, d_fe, rtol=1e-7)
    assert_allclose(ld.deflection_m - d0, d_fe - d0_fe, rtol=2e-6)
    assert_allclose(f_core[0], f_fe[0], rtol=1e-8)
    assert_allclose(f_core[0] - f0, f_fe[0] - f0_fe[0], rtol=2e-6)
    # The load really moved both, far beyond the tolerances.
    assert abs(d_fe - d0_fe) > 3e-5 * abs(d0_fe)
    assert abs(f_fe[0] - f0_fe[0]) > 2e-5 * f0_fe[0]


@pytest.mark.parametrize("direction", ["sense", "drive"])
@pytest.mark.parametrize("load", ["combined-16g", "axial+16g"])
def test_loaded_response_converges_with_mode_count(direction: str, load: str) -> None:
    """Galerkin convergence under load: the error of the deflection's and the frequency's
    change against the FE, at n = 1, 2, 4, 8 modes (Table 1, 0.8 V_pi).

    Measured: n = 1 misses by 3e-5 to 1e-3 (the distributed load and the geometric stiffness
    are not in the first mode's shape), n = 2 by 2e-6 to 5e-4, n = 4 by 4e-6 at most,
    n = 8 by 1.4e-7 at most (the FE's own level).
    """
    from cberb_ros.model.acceleration import loaded_point

    device = DeviceParameters()
    vdc = 0.8 * exact_pull_in_voltage(device, direction)
    d_fe, f_fe = fe_loaded(device, direction, vdc, *LOADS[load])
    d0_fe, f0_fe = fe_loaded(device, direction, vdc, 0.0, 0.0)
    lateral, axial = LOADS[load]
    f = (axial, lateral, 0.0) if direction == "sense" else (axial, 0.0, lateral)
    vd, vs = (0.0, vdc) if direction == "sense" else (vdc, 0.0)
    errs = []
    for n in (1, 2, 4, 8):
        op = OperatingPoint(device, vd, vs, n_modes=n)
        lp, zero = loaded_point(op, f), loaded_point(op, (0.0, 0.0, 0.0))
        dd = lp.direction(direction).deflection_m - zero.direction(direction).deflection_m
        df = lp.uncoupled_frequencies_hz(direction)[0] - zero.uncoupled_frequencies_hz(direction)[0]
        errs.append(max(abs(dd / (d_fe - d0_fe) - 1), abs(df / (f_fe[0] - f0_fe[0]) - 1)))
    assert errs[0] > 2e-5  # the single mode really misses
    assert errs[1] < errs[0]
    assert errs[2] < 1e-5
    assert errs[3] < 5e-7
    assert errs[3] < 1e-2 * errs[0]


def test_fe_geometric_stiffness_buckling_load() -> None:
    """The FE's geometric stiffness itself: a bare beam (a 1 nm body) standing on its clamp
    buckles under its own weight at rho A f L^3 / E I = 7.837 (Greenhill); 1e-3 (seen 1e-5)."""
    device = DeviceParameters().with_overrides(
        {"body_length": 1e-9, "body_width": 1e-9, "body_thickness": 1e-9, "eccentricity": 1e-9}
    )
    n_el = 40
    fe = FEModel(device, "drive", n_el)
    _, geo = fe_load_and_geometric(device, fe, n_el)
    m_line = device.density * device.beam_width * device.beam_thickness
    mu = eigh(-geo, fe.k, eigvals_only=True)[-1]
    f_crit = 1.0 / mu
    assert_allclose(m_line * f_crit * fe.length**3 / fe.ei, 7.837, rtol=1e-3)
