"""Natural frequencies of the spinning gyroscope: closed form (n = 1) and eigenvalues (any n)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InstabilityError, ParameterError
from .reduced import CharacteristicCoefficients, OperatingPoint

__all__ = [
    "frequencies_from_coefficients",
    "frequency_pair_scalar",
    "FrequencySweep",
    "coupled_frequencies",
    "all_coupled_frequencies_hz",
    "whirl_sign",
    "whirl_sign_from_eigenvectors",
    "damped_eigenvalues",
    "instability_region",
    "split_slope_hz_per_rad_s",
    "stable_mask",
]


@dataclass(frozen=True)
class FrequencySweep:
    """Lower and upper modal frequencies of the first mode pair at each spin rate.

    ``stable`` is False where a branch has lost stability; there the reported frequency is
    the oscillation frequency |Im s| / 2 pi of the unstable eigenvalue (0 for divergence).
    """

    omega_rad_s: NDArray[np.float64]
    lower_hz: NDArray[np.float64]
    upper_hz: NDArray[np.float64]
    stable: NDArray[np.bool_]

    @property
    def split_hz(self) -> NDArray[np.float64]:
        return np.asarray(self.upper_hz - self.lower_hz)


MAX_RATE_RAD_S = 1e9  # far past the instability; keeps Omega^4 terms inside float64


def _rates(omega_rad_s: ArrayLike) -> NDArray[np.float64]:
    w = np.asarray(omega_rad_s, dtype=float)
    if not np.all(np.isfinite(w)):
        bad = w[~np.isfinite(w)].flat[0]
        raise ParameterError(f"omega={bad!r} rad/s is not finite; allowed: a finite spin rate")
    if np.any(np.abs(w) > MAX_RATE_RAD_S):
        bad = w[np.abs(w) > MAX_RATE_RAD_S].flat[0]
        raise ParameterError(
            f"omega={bad:g} rad/s is beyond any spinning MEMS device; "
            f"allowed: |omega| <= {MAX_RATE_RAD_S:g} rad/s"
        )
    return w


def stable_mask(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.bool_]:
    """True where both single-mode branches oscillate with real frequencies (n = 1)."""
    c = op.coefficients
    u = (_rates(omega_rad_s) * op.time_ref_s) ** 2
    k_p = c.k_p - u * c.a_p
    k_q = c.k_q - u * c.a_q
    e = k_p * k_q
    c2 = c.c20 + c.c21 * u
    disc = (
        (c.delta0 + c.delta1 * u) ** 2
        + 2 * u * c.g**2 * (c.sigma0 + c.sigma1 * u)
        + (u * c.g**2) ** 2
    )
    return np.asarray((e > 0) & (c2 > 0) & (disc >= 0))


def coupled_frequencies(op: OperatingPoint, omega_rad_s: ArrayLike) -> FrequencySweep:
    """Modal frequencies of the single-mode model (Eq. 7) at every spin rate, vectorised.

    Uses the lower root 2E / (C2 + sqrt(D)) and the cancellation-free discriminant, so the
    split stays accurate at mode matching. For n_modes > 1 use ``all_coupled_frequencies_hz``.
    """
    return frequencies_from_coefficients(op.coefficients, op.time_ref_s, _rates(omega_rad_s))


def frequencies_from_coefficients(
    c: CharacteristicCoefficients, time_ref_s: float, omega_rad_s: ArrayLike
) -> FrequencySweep:
    """``coupled_frequencies`` for any coefficients, e.g. a perturbed device's.

    ``c.k_p`` and ``c.k_q`` may be arrays of the rates' shape (a stiffness per sample, as
    the error model's bias noise and temperature give); nothing is validated here.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    u = (w * time_ref_s) ** 2
    k_p = c.k_p - u * c.a_p
    k_q = c.k_q - u * c.a_q
    gu = u * c.g**2
    e = k_p * k_q
    c2 = c.m_p * k_q + c.m_q * k_p + gu
    disc = (c.m_p * k_q - c.m_q * k_p) ** 2 + 2 * gu * (c.m_p * k_q + c.m_q * k_p) + gu**2
    stable = (e > 0) & (c2 > 0) & (disc >= 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.where(stable, disc, 0.0))
        x_hi = (c2 + root) / (2 * c.c4)
        x_lo = 2 * e / (c2 + root)
    scale = 1.0 / (2 * math.pi * time_ref_s)
    # Mean and half-split separately: the split (x2 - x1) / (w1 + w2) = root / (C4 (w1 + w2))
    # keeps full relative accuracy, and the final f_mean -/+ f_half rounds each frequency once,
    # so upper_hz - lower_hz is exact to one unit in the last place of the frequency.
    w_lo = np.sqrt(np.where(stable, x_lo, 1.0))
    w_hi = np.sqrt(np.where(stable, x_hi, 1.0))
    half = np.where(stable, root, 0.0) / (2 * c.c4 * (w_lo + w_hi)) * scale
    mean = 0.5 * (w_lo + w_hi) * scale
    lower = np.asarray(mean - half)
    upper = np.asarray(mean + half)
    if not np.all(stable):
        # Unstable: frequencies of the complex roots s^2 = -x.
        uc = np.asarray(~stable)
        rd = np.sqrt(np.broadcast_to(disc, uc.shape)[uc].astype(complex))
        c2u = np.broadcast_to(c2, uc.shape)[uc]
        xs = np.stack([(c2u - rd) / (2 * c.c4), (c2u + rd) / (2 * c.c4)])
        f = np.sort(np.abs(np.sqrt(-xs).imag), axis=0) * scale
        lower = np.array(np.broadcast_to(lower, uc.shape))
        upper = np.array(np.broadcast_to(upper, uc.shape))
        lower[uc], upper[uc] = f[0], f[1]
    return FrequencySweep(np.array(w, dtype=float), lower, upper, np.asarray(stable))


def frequency_pair_scalar(
    c: CharacteristicCoefficients,
    time_ref_s: float,
    omega_rad_s: float,
    k_p: float,
    k_q: float,
) -> tuple[float, float] | None:
    """(lower_hz, upper_hz) of one rate with these stiffnesses, in plain floats.

    The same operations in the same order as ``frequencies_from_coefficients`` (IEEE
    arithmetic rounds each identically), so the pair is bit for bit the vectorised one; the
    per-sample path of the error model uses it. None where the rate is unstable.
    """
    wt = omega_rad_s * time_ref_s
    u = wt * wt
    kp = k_p - u * c.a_p
    kq = k_q - u * c.a_q
    gu = u * c.g**2
    e = kp * kq
    mkq, mkp = c.m_p * kq, c.m_q * kp
    c2 = mkq + mkp + gu
    d = mkq - mkp
    disc = d * d + 2 * gu * (mkq + mkp) + gu * gu
    if not (e > 0 and c2 > 0 and disc >= 0):
        return None
    root = math.sqrt(disc)
    x_hi = (c2 + root) / (2 * c.c4)
    x_lo = 2 * e / (c2 + root)
    scale = 1.0 / (2 * math.pi * time_ref_s)
    w_lo = math.sqrt(x_lo)
    w_hi = math.sqrt(x_hi)
    half = root / (2 * c.c4 * (w_lo + w_hi)) * scale
    mean = 0.5 * (w_lo + w_hi) * scale
    return mean - half, mean + half


def _state_matrices(op: OperatingPoint, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """First-order state matrices (len, 4n, 4n) of the n-mode model, nondimensional time."""
    s, d = op.sense, op.drive
    n = op.n_modes
    wh = omega * op.time_ref_s
    mass = np.zeros((2 * n, 2 * n))
    mass[:n, :n], mass[n:, n:] = s.mass, d.mass
    minv = np.linalg.inv(mass)
    cp, cq = op.damping
    g = op.gyroscopic
    big = np.zeros((wh.size, 4 * n, 4 * n))
    for i, om in enumerate(wh):
        k = np.zeros((2 * n, 2 * n))
        k[:n, :n] = s.stiffness - om**2 * s.centrifugal
        k[n:, n:] = d.stiffness - om**2 * d.centrifugal
        c = np.zeros((2 * n, 2 * n))
        c[:n, :n], c[n:, n:] = cp, cq
        c[:n, n:] = -om * g
        c[n:, :n] = om * g.T
        big[i, : 2 * n, 2 * n :] = np.eye(2 * n)
        big[i, 2 * n :, : 2 * n] = -minv @ k
        big[i, 2 * n :, 2 * n :] = -minv @ c
    return big.astype(complex)


def damped_eigenvalues(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.complex128]:
    """Eigenvalues s (1/s) of the damped n-mode model at each rate: shape (len, 4n).

    s = -sigma + i omega_d; sorted by imaginary part.
    """
    w = np.atleast_1d(_rates(omega_rad_s))
    ev = np.linalg.eigvals(_state_matrices(op, w)) / op.time_ref_s
    order = np.argsort(ev.imag, axis=1, kind="stable")
    return np.asarray(np.take_along_axis(ev, order, axis=1))


def all_coupled_frequencies_hz(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.float64]:
    """All 2n oscillation frequencies |Im s| / 2 pi (Hz), ascending: shape (len, 2n)."""
    ev = damped_eigenvalues(op, omega_rad_s)
    n2 = 2 * op.n_modes
    return np.asarray(np.sort(np.abs(ev.imag), axis=1)[:, ::2][:, :n2] / (2 * np.pi))


def whirl_sign(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.int8]:
    """Whirl sign of the lower mode about axis 1 (+1 from axis 2 toward 3), 0 at rest.

    For the single-mode model the eigenvector gives q/p = -i (k_p - m_p x1) / (omega Omega G),
    and k_p - m_p x1 > 0 on the stable branch, so the sign is sign(Omega G).
    ``whirl_sign_from_eigenvectors`` computes it from the complex eigenvectors instead.
    """
    w = _rates(omega_rad_s)
    return np.asarray(np.sign(w * op.coefficients.g).astype(np.int8))


def whirl_sign_from_eigenvectors(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.int8]:
    """Whirl sign of the lowest positive-frequency mode from the eigenvectors (any n).

    The body's centre of mass moves as Y = Re(y e^{i w t}), Z = Re(z e^{i w t}); the whirl
    Y Z' - Z Y' has the sign of Im(y conj(z)) for w > 0.
    """
    w = np.atleast_1d(_rates(omega_rad_s))
    n = op.n_modes
    mats = _state_matrices(op, w)
    vals, vecs = np.linalg.eig(mats)
    out = np.zeros(w.size, dtype=np.int8)
    cs, cd = op.sense.com_factor, op.drive.com_factor
    for i in range(w.size):
        pos = np.flatnonzero(vals[i].imag > 0)
        if pos.size == 0 or w[i] == 0.0:
            continue
        j = pos[np.argmin(vals[i].imag[pos])]
        vec = vecs[i][:, j]
        y = cs @ vec[:n]
        z = cd @ vec[n : 2 * n]
        out[i] = np.sign(np.imag(y * np.conj(z)))
    return out


def instability_region(op: OperatingPoint) -> list[tuple[float, float]]:
    """Spin-rate intervals [lo, hi] (rad/s, |Omega|) where a branch of the n = 1 model is unstable.

    Boundaries are the positive roots of E(u), C2(u) and D(u), exactly; hi may be inf.
    """
    c = op.coefficients
    cands: list[float] = []
    for coeffs in ((c.e4, c.e2_coef, c.e0), (0.0, c.c21, c.c20), (c.d2, c.d1, c.d0)):
        roots = np.roots([x for x in coeffs]) if any(coeffs[:2]) else np.array([])
        cands += [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0]
    cands = sorted(set(cands))
    edges = [0.0, *cands, (cands[-1] * 2 + 1.0) if cands else 1.0]
    intervals: list[tuple[float, float]] = []
    t = op.time_ref_s
    for j in range(len(edges) - 1):
        mid = 0.5 * (edges[j] + edges[j + 1])
        if j == len(edges) - 2:
            mid = edges[j] * 1.5 + 1e-3
        if not stable_mask(op, np.sqrt(mid) / t)[()]:
            lo = math.sqrt(edges[j]) / t
            hi = math.sqrt(edges[j + 1]) / t if j < len(edges) - 2 else math.inf
            if intervals and math.isclose(intervals[-1][1], lo):
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return intervals


def check_stable(op: OperatingPoint, omega_rad_s: ArrayLike) -> None:
    """Raise InstabilityError naming the first rate inside the instability region."""
    w = _rates(omega_rad_s)
    ok = stable_mask(op, w)
    if not np.all(ok):
        bad = float(np.asarray(w)[~ok].flat[0])
        region = instability_region(op)
        spans = ", ".join(
            f"{lo:.6g} <= |omega| <= {hi:.6g}" if math.isfinite(hi) else f"|omega| >= {lo:.6g}"
            for lo, hi in region
        )
        raise InstabilityError(
            f"omega={bad:g} rad/s is inside the instability region ({spans} rad/s); "
            f"allowed: any rate outside it"
        )


def split_slope_hz_per_rad_s(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.float64]:
    """d(upper_hz - lower_hz) / d omega (Hz per rad/s), analytic, single-mode model."""
    c = op.coefficients
    w = _rates(omega_rad_s)
    # The slope is odd in omega; evaluate at |omega| (at 0 take a tiny one-sided step).
    wa = np.where(np.abs(w) == 0, 1e-9, np.abs(w))
    sw = coupled_frequencies(op, wa)
    t = op.time_ref_s
    u = (wa * t) ** 2
    x = np.stack([(2 * np.pi * t * sw.lower_hz) ** 2, (2 * np.pi * t * sw.upper_hz) ** 2])
    e_prime = c.e2_coef + 2 * c.e4 * u
    k_p = c.k_p - u * c.a_p
    k_q = c.k_q - u * c.a_q
    gu = u * c.g**2
    root = np.sqrt((c.m_p * k_q - c.m_q * k_p) ** 2 + 2 * gu * (c.m_p * k_q + c.m_q * k_p) + gu**2)
    # C4 x^2 - C2 x + E = 0  =>  dx/du = (c21 x - E') / (2 C4 x - C2), 2 C4 x - C2 = -/+ root.
    dx_du = (c.c21 * x - e_prime) / np.stack([-root, root])
    domega_hat = dx_du * (2 * wa * t**2) / (2 * np.sqrt(x))  # d omega_hat / d Omega
    slope = (domega_hat[1] - domega_hat[0]) / (2 * np.pi * t)
    return np.asarray(np.sign(np.where(w == 0, 1.0, w)) * slope)
