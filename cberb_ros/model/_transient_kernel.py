"""Compiled inner loop of the transient model: fixed-step RK4 of the device and its loops.

Everything here is nondimensional (time in ``t_ref``, displacements in metres, forces over
``stiffness_ref``) and written as scalar loops, which numba compiles to machine code; without
numba the same functions run as plain Python (about 500 times slower, correct).

State of the mechanics ``x`` (length 4n): p (n), q (n), p' (n), q' (n). Loop state ``ls``
(one row per loop, see the ``_L_*`` column names): NCO phase and frequency, the PLL
integrator, the demodulator's low-passed phasor, the AGC integrator and drive amplitude,
and the whirl detector.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

try:  # numba is an optional accelerator: the kernel is plain Python without it
    from numba import njit as _njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def _njit(*args: Any, **kwargs: Any) -> Callable[[Any], Any]:  # type: ignore[no-redef]
        def wrap(f: Any) -> Any:
            return f

        return wrap


__all__ = [
    "HAVE_NUMBA",
    "PROFILE_CONSTANT",
    "PROFILE_STEP",
    "PROFILE_SINE",
    "PROFILE_CHIRP",
    "LOOP_COLUMNS",
    "run",
    "rate_at",
]

PROFILE_CONSTANT = 0
PROFILE_STEP = 1
PROFILE_SINE = 2
PROFILE_CHIRP = 3

# Columns of the loop state.
_L_THETA = 0  # NCO phase (unwrapped), rad
_L_OMEGA = 1  # NCO frequency, nondimensional rad per t_ref
_L_PLL_I = 2  # PLL integrator
_L_RE = 3  # low-passed demodulated phasor, real part
_L_IM = 4  # imaginary part
_L_AGC_I = 5  # AGC integrator
_L_U = 6  # drive amplitude (force in the pattern's mass-normalised units)
_L_WHIRL = 7  # whirl detector Im(conj(P) Q) of the slow axis phasors
_L_PR = 8  # Y phasor at this loop's NCO, low-passed below the modes' beat: real
_L_PI = 9  # imaginary
_L_QR = 10  # Z phasor: real
_L_QI = 11  # imaginary
LOOP_COLUMNS = 12


@_njit(cache=True)
def rate_at(t_s: float, kind: int, prm: np.ndarray) -> tuple[float, float]:
    """Spin rate (rad/s) and its derivative (rad/s^2) of the profile at time ``t_s``."""
    if kind == PROFILE_CONSTANT:
        return prm[0], 0.0
    if kind == PROFILE_STEP:
        # Raised-cosine ramp from prm[0] to prm[1] starting at prm[2], lasting prm[3]:
        # a finite angular acceleration, so the Euler force stays bounded.
        t0, rise = prm[2], prm[3]
        if t_s <= t0:
            return prm[0], 0.0
        if t_s >= t0 + rise:
            return prm[1], 0.0
        s = (t_s - t0) / rise
        d = prm[1] - prm[0]
        return prm[0] + d * 0.5 * (1.0 - math.cos(math.pi * s)), d * 0.5 * math.pi / rise * (
            math.sin(math.pi * s)
        )
    if kind == PROFILE_SINE:
        w = 2.0 * math.pi / prm[2]
        return prm[0] + prm[1] * math.sin(w * t_s), prm[1] * w * math.cos(w * t_s)
    # Linear chirp from prm[2] Hz to prm[3] Hz over prm[4] s, offset prm[0], amplitude prm[1].
    f1, f2, dur = prm[2], prm[3], prm[4]
    k = (f2 - f1) / dur
    ph = 2.0 * math.pi * (f1 * t_s + 0.5 * k * t_s * t_s)
    dph = 2.0 * math.pi * (f1 + k * t_s)
    return prm[0] + prm[1] * math.sin(ph), prm[1] * dph * math.cos(ph)


@_njit(cache=True)
def _electrostatic(y: float, bnd: float, hg: float) -> float:
    """Dynamic parallel-plate force over stiffness_ref at CoM displacement y (metres).

    F(d + y) - F(d) for F = beta / (g - x)^2, in the cancellation-free form
    beta y (2h - y) / (h^2 (h - y)^2) with h = g - d; its slope at y = 0 is 2 beta / h^3,
    the linearised electrostatic stiffness.
    """
    r = hg - y
    return bnd * y * (2.0 * hg - y) / (hg * hg * r * r)


@_njit(cache=True)
def _rhs(
    x: np.ndarray,
    out: np.ndarray,
    n: int,
    minv: np.ndarray,
    cmat: np.ndarray,
    kel: np.ndarray,
    acen: np.ndarray,
    gsk: np.ndarray,
    com: np.ndarray,
    bnd: np.ndarray,
    hg: np.ndarray,
    wh: float,
    dwh: float,
    fy: float,
    fz: float,
    xi: np.ndarray,
    force: np.ndarray,
) -> None:
    n2 = 2 * n
    ycm = 0.0
    zcm = 0.0
    for i in range(n):
        ycm += com[i] * x[i]
        zcm += com[n + i] * x[n + i]
    f_y = _electrostatic(ycm, bnd[0], hg[0]) + fy
    f_z = _electrostatic(zcm, bnd[1], hg[1]) + fz
    w2 = wh * wh
    for i in range(n2):
        acc = xi[i]
        for j in range(n2):
            acc -= cmat[i, j] * x[n2 + j]
            acc -= (kel[i, j] - w2 * acen[i, j]) * x[j]
            # Coriolis (skew G) on velocities and the Euler force (half of it) on positions.
            acc += gsk[i, j] * (wh * x[n2 + j] + 0.5 * dwh * x[j])
        force[i] = acc
    for i in range(n):
        force[i] += com[i] * f_y
        force[n + i] += com[n + i] * f_z
    for i in range(n2):
        out[i] = x[n2 + i]
        acc = 0.0
        for j in range(n2):
            acc += minv[i, j] * force[j]
        out[n2 + i] = acc


@_njit(cache=True)
def _drive(
    ls: np.ndarray,
    nloops: int,
    trig: np.ndarray,
    col: int,
    wre: np.ndarray,
    wim: np.ndarray,
    sqm: np.ndarray,
) -> tuple[float, float]:
    """CoM drive forces of all loops at a stage of the step (NCO phase from ``trig``)."""
    fy = 0.0
    fz = 0.0
    for k in range(nloops):
        co = trig[k, 2 * col]
        s = trig[k, 2 * col + 1]
        u = ls[k, _L_U]
        # Force Re[w i e^{i theta}] in the mass-normalised pattern: in phase with velocity.
        fy += u * sqm[0] * (-wre[k, 0] * s - wim[k, 0] * co)
        fz += u * sqm[1] * (-wre[k, 1] * s - wim[k, 1] * co)
    return fy, fz


@_njit(cache=True)
def run(
    x: np.ndarray,
    ls: np.ndarray,
    tau0: float,
    nsteps: int,
    dec: int,
    h: float,
    t_ref: float,
    n: int,
    minv: np.ndarray,
    cmat: np.ndarray,
    kel: np.ndarray,
    acen: np.ndarray,
    gsk: np.ndarray,
    com: np.ndarray,
    bnd: np.ndarray,
    hg: np.ndarray,
    prof_kind: int,
    prof: np.ndarray,
    euler: float,
    nloops: int,
    wre: np.ndarray,
    wim: np.ndarray,
    sqm: np.ndarray,
    target: np.ndarray,
    gains: np.ndarray,
    alpha: float,
    alpha_w: float,
    noise_chol: np.ndarray,
    noise_on: bool,
    out_tau: np.ndarray,
    out_theta: np.ndarray,
    out_amp: np.ndarray,
    out_whirl: np.ndarray,
    out_ycm: np.ndarray,
) -> int:
    """Advance ``nsteps`` RK4 steps of nondimensional size ``h`` from ``tau0``; in place.

    Every ``dec`` steps one row of the outputs is written: time, each loop's NCO phase,
    demodulated amplitude and whirl detector, and the CoM displacements (Y, Z). ``gains``
    rows: (omega_c, kp, ki, u0, kap, kai) per loop. Returns the rows written.
    """
    n4 = 4 * n
    n2 = 2 * n
    k1 = np.empty(n4)
    k2 = np.empty(n4)
    k3 = np.empty(n4)
    k4 = np.empty(n4)
    xs = np.empty(n4)
    xi = np.zeros(n2)
    force = np.empty(n2)
    z = np.empty(n2)
    # cos, sin of each NCO phase at the start, middle and end of the step.
    trig = np.zeros((max(nloops, 1), 6))
    row = 0
    tau = tau0
    for step in range(nsteps):
        if noise_on:
            # Thermal force held over the step (white, variance S / (2 dt) per component).
            for i in range(n2):
                z[i] = np.random.standard_normal()  # noqa: NPY002 (numba supports this API only)
            for i in range(n2):
                acc = 0.0
                for j in range(i + 1):
                    acc += noise_chol[i, j] * z[j]
                xi[i] = acc
        t_s = tau * t_ref
        w_a, dw_a = rate_at(t_s, prof_kind, prof)
        w_b, dw_b = rate_at(t_s + 0.5 * h * t_ref, prof_kind, prof)
        w_c, dw_c = rate_at(t_s + h * t_ref, prof_kind, prof)
        wa, dwa = w_a * t_ref, euler * dw_a * t_ref * t_ref
        wb, dwb = w_b * t_ref, euler * dw_b * t_ref * t_ref
        wc, dwc = w_c * t_ref, euler * dw_c * t_ref * t_ref
        for k in range(nloops):
            th = ls[k, _L_THETA]
            c0, s0 = math.cos(th), math.sin(th)
            ch, sh = math.cos(0.5 * h * ls[k, _L_OMEGA]), math.sin(0.5 * h * ls[k, _L_OMEGA])
            c1, s1 = c0 * ch - s0 * sh, s0 * ch + c0 * sh
            trig[k, 0], trig[k, 1] = c0, s0
            trig[k, 2], trig[k, 3] = c1, s1
            trig[k, 4], trig[k, 5] = c1 * ch - s1 * sh, s1 * ch + c1 * sh
        fy, fz = _drive(ls, nloops, trig, 0, wre, wim, sqm)
        _rhs(x, k1, n, minv, cmat, kel, acen, gsk, com, bnd, hg, wa, dwa, fy, fz, xi, force)
        fy, fz = _drive(ls, nloops, trig, 1, wre, wim, sqm)
        for i in range(n4):
            xs[i] = x[i] + 0.5 * h * k1[i]
        _rhs(xs, k2, n, minv, cmat, kel, acen, gsk, com, bnd, hg, wb, dwb, fy, fz, xi, force)
        for i in range(n4):
            xs[i] = x[i] + 0.5 * h * k2[i]
        _rhs(xs, k3, n, minv, cmat, kel, acen, gsk, com, bnd, hg, wb, dwb, fy, fz, xi, force)
        fy, fz = _drive(ls, nloops, trig, 2, wre, wim, sqm)
        for i in range(n4):
            xs[i] = x[i] + h * k3[i]
        _rhs(xs, k4, n, minv, cmat, kel, acen, gsk, com, bnd, hg, wc, dwc, fy, fz, xi, force)
        for i in range(n4):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        tau += h
        # Loops: one digital update per step from the pickoffs at the end of the step.
        ycm = 0.0
        zcm = 0.0
        vy = 0.0
        vz = 0.0
        for i in range(n):
            ycm += com[i] * x[i]
            zcm += com[n + i] * x[n + i]
            vy += com[i] * x[n2 + i]
            vz += com[n + i] * x[n2 + n + i]
        for k in range(nloops):
            ls[k, _L_THETA] += ls[k, _L_OMEGA] * h
            om = ls[k, _L_OMEGA]
            # Analytic pickoffs from displacement and velocity: Y - i Y' / omega.
            yr, yi = sqm[0] * ycm, -sqm[0] * vy / om
            zr, zi = sqm[1] * zcm, -sqm[1] * vz / om
            # Projection on the loop's pattern, conj(w) . (Y_a, Z_a).
            pr = wre[k, 0] * yr + wim[k, 0] * yi + wre[k, 1] * zr + wim[k, 1] * zi
            pi_ = wre[k, 0] * yi - wim[k, 0] * yr + wre[k, 1] * zi - wim[k, 1] * zr
            # The NCO phase at the end of the step: the rotation already computed.
            c = trig[k, 4]
            s = trig[k, 5]
            dr = pr * c + pi_ * s
            di = pi_ * c - pr * s
            ls[k, _L_RE] += alpha * (dr - ls[k, _L_RE])
            ls[k, _L_IM] += alpha * (di - ls[k, _L_IM])
            phase = math.atan2(ls[k, _L_IM], ls[k, _L_RE])
            amp = math.hypot(ls[k, _L_RE], ls[k, _L_IM])
            ls[k, _L_PLL_I] += gains[k, 2] * phase * h
            ls[k, _L_OMEGA] = gains[k, 0] + gains[k, 1] * phase + ls[k, _L_PLL_I]
            err = target[k] - amp
            ls[k, _L_AGC_I] += gains[k, 5] * err * h
            ls[k, _L_U] = gains[k, 3] + gains[k, 4] * err + ls[k, _L_AGC_I]
            # Whirl detector: the axis phasors at this loop's frequency, low-passed below the
            # beat with the other mode (whose own whirl would cancel this one's), then
            # Im(conj(P) Q).
            ls[k, _L_PR] += alpha_w * (yr * c + yi * s - ls[k, _L_PR])
            ls[k, _L_PI] += alpha_w * (yi * c - yr * s - ls[k, _L_PI])
            ls[k, _L_QR] += alpha_w * (zr * c + zi * s - ls[k, _L_QR])
            ls[k, _L_QI] += alpha_w * (zi * c - zr * s - ls[k, _L_QI])
            ls[k, _L_WHIRL] = ls[k, _L_PR] * ls[k, _L_QI] - ls[k, _L_PI] * ls[k, _L_QR]
        if (step + 1) % dec == 0:
            out_tau[row] = tau
            for k in range(nloops):
                out_theta[row, k] = ls[k, _L_THETA]
                out_amp[row, k] = math.hypot(ls[k, _L_RE], ls[k, _L_IM])
                out_whirl[row, k] = ls[k, _L_WHIRL]
            out_ycm[row, 0] = ycm
            out_ycm[row, 1] = zcm
            row += 1
    return row


@_njit(cache=True)
def seed(value: int) -> None:
    """Seed the kernel's random stream (numba's own generator when compiled)."""
    np.random.seed(value)  # noqa: NPY002 (seeds numba's generator when compiled)
