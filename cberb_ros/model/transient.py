"""The resonator in time: the reduced equations integrated, with the loops that read them.

Equations of motion in the rotating frame, nondimensional time tau = t / t_ref, p and q in
metres (the eigenvalue model's matrices, ``reduced``):

    M_p p'' + C_p p' - W G q' - W'/2 G q + (K_el,p - W^2 A_p) p = c_s [f_s(c_s.p) + F_y] + xi_p
    M_q q'' + C_q q' + W G^T p' + W'/2 G^T p + (K_el,q - W^2 A_q) q = c_d [f_d(c_d.q) + F_z] + xi_q

with W = Omega t_ref. f is the parallel-plate force at the body's centre of mass about the
static equilibrium, kept nonlinear (``_transient_kernel._electrostatic``); linearised it is
the softening k_e c c^T that ``OperatingPoint`` puts in its stiffness. W'/2 G is the Euler
force of a changing rate (the skew part of the gyroscopic coupling; it vanishes at constant
rate, where the equations are exactly the eigenvalue model's). xi is the thermal force
(white, one-sided density 4 k_B T C), F_y and F_z the loops' drive forces at the CoM.

The readout (``simulate``): two self-oscillation loops, one per modal frequency. Each loop
regenerates its drive from a numerically controlled oscillator (NCO) that a phase-locked
loop keeps in phase with its mode's velocity, scaled by an amplitude regulator (AGC): the
PLL + AGC drive loop of MEMS gyroscopes, run on both modes as in the quadrature-FM readout
of Zotov, Trusov and Shkel (J. Microelectromech. Syst. 21(2), 398-405, 2012). The NCO
frequency is the loop's frequency reading. Each loop drives and reads one pattern of the
centre of mass's motion (Y along axis 2, Z along axis 3, mass-normalised):

- ``whirl`` (mode-matched devices): the circular orbits (1, -i) and (1, i) / sqrt(2), the
  forward and backward whirl that are the matched device's eigenmodes at any rate (Zotov et
  al.'s circular QFM orbit); the loop's whirl direction gives the rate's sign.
- ``axis`` (mismatched devices): Y alone and Z alone, each direction its own oscillator, as
  in Lissajous FM (Izyumin, Kline, Horsley et al., Berkeley EECS-2015-26) without its
  modulation readout; the whirl sign comes from the phase of the other axis' pickoff.
- ``modal`` (mismatched devices, the default there): the two mode shapes at the readout's
  own rate estimate (``_ShapeFilter``), held at the shapes at rest (the axes) below
  ``LoopSettings.modal_threshold_rad_s``, where that estimate is mostly noise.

Pickoffs are analytic (displacement and velocity, Y - i Y'/omega), so demodulation has no
2 f image to filter. The PLL is a PI loop whose zero sits on the mode's mechanical pole
omega / (2 Q): the resonator's phase then drops out of the loop and the NCO follows the
eigenfrequency through exactly a first-order low-pass of bandwidth ``tracker_bandwidth_hz``
(see ``readout_response``), whatever Q is.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import _transient_kernel as kern
from .averaging import amplitude_frequency_shift_hz
from .errors import ParameterError
from .gyroscopic import coupled_frequencies
from .inversion import invert_rate_unchecked
from .modes import Direction
from .reduced import DirectionModel, OperatingPoint
from .sensitivity import BOLTZMANN_J_PER_K, check_amplitude, modal_mass_at_com_kg

__all__ = [
    "DEFAULT_AMPLITUDE_M",
    "AmplitudeSweep",
    "LoopSettings",
    "RateProfile",
    "TransientModel",
    "TransientResult",
    "amplitude_sweep",
    "free_oscillation_frequencies_hz",
    "readout_response",
    "simulate",
]

DEFAULT_AMPLITUDE_M = 0.2e-6  # carrier amplitude of the CoM, as the physics-errors issue sets
DEFAULT_STEPS_PER_PERIOD = 400  # RK4: halving the step moves the frequencies < 1e-9 (tested)
PATTERNS = ("auto", "whirl", "modal", "axis")
# Below ~10 rad/s the 10 V / 5 V split moves by < 0.05 Hz (quadratic in the rate), so a
# rate read from it is mostly noise there, while the shapes at rest are exact at rest.
DEFAULT_MODAL_THRESHOLD_RAD_S = 10.0
SHAPE_SMOOTHING = 0.2  # per 20 ms chunk: the shape filter's frequencies average ~0.1 s


@dataclass(frozen=True)
class RateProfile:
    """Spin rate against time: constant, step (raised-cosine ramp), sine or linear chirp.

    ``omega_rad_s`` is the constant rate, the step's start and the sine's offset;
    ``amplitude_rad_s`` the step's size or the sine's amplitude; ``period_s`` the sine's
    period; ``t0_s`` and ``rise_s`` the step's start and ramp; ``f1_hz``, ``f2_hz`` and
    ``sweep_s`` the chirp's start and end frequencies and duration.
    """

    kind: str = "constant"
    omega_rad_s: float = 0.0
    amplitude_rad_s: float = 0.0
    period_s: float = 0.1
    t0_s: float = 0.0
    rise_s: float = 1e-4
    f1_hz: float = 1.0
    f2_hz: float = 100.0
    sweep_s: float = 1.0

    def code(self) -> tuple[int, NDArray[np.float64]]:
        """(kind code, parameters) as the kernel reads them."""
        if self.kind == "constant":
            return kern.PROFILE_CONSTANT, np.array([self.omega_rad_s])
        if self.kind == "step":
            end = self.omega_rad_s + self.amplitude_rad_s
            return kern.PROFILE_STEP, np.array([self.omega_rad_s, end, self.t0_s, self.rise_s])
        if self.kind == "sine":
            return kern.PROFILE_SINE, np.array(
                [self.omega_rad_s, self.amplitude_rad_s, self.period_s]
            )
        if self.kind == "chirp":
            return kern.PROFILE_CHIRP, np.array(
                [self.omega_rad_s, self.amplitude_rad_s, self.f1_hz, self.f2_hz, self.sweep_s]
            )
        raise ParameterError(f"profile kind={self.kind!r}; allowed: constant, step, sine, chirp")

    def rate(self, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """The applied rate (rad/s) at each time."""
        kind, prm = self.code()
        return np.array([kern.rate_at(float(t), kind, prm)[0] for t in np.asarray(t_s)])


@dataclass(frozen=True)
class LoopSettings:
    """The two frequency loops.

    Args:
        tracker_bandwidth_hz: closed-loop bandwidth B of each PLL (the measurement model's
            tracker bandwidth), Hz.
        amplitude_sense_m, amplitude_drive_m: CoM carrier amplitudes the AGCs hold, m: the
            sense (Y) and drive (Z) loop in ``axis``; the lower and upper loop's amplitude on
            each axis in ``whirl``.
        pattern: ``auto`` (``whirl`` where the zero-rate split is below B, else ``axis``),
            ``whirl`` or ``axis``.
        agc_bandwidth_hz: closed-loop bandwidth of the AGCs (None: B).
        lpf_factor: demodulator low-pass corner in units of B.
        pole_zero: put the PLL's zero on the mechanical pole (False: on 0.1 of it, a
            detuned design, to show what that does).
        modal_threshold_rad_s: ``modal`` only: the shapes follow the rate estimate from
            this rate on and return to the shapes at rest (the axes of a mismatched
            device) below half of it, rad/s. 0: they follow the estimate at any rate.
    """

    tracker_bandwidth_hz: float = 50.0
    amplitude_sense_m: float = DEFAULT_AMPLITUDE_M
    amplitude_drive_m: float = DEFAULT_AMPLITUDE_M
    pattern: str = "auto"
    agc_bandwidth_hz: float | None = None
    lpf_factor: float = 20.0
    pole_zero: bool = True
    modal_threshold_rad_s: float = DEFAULT_MODAL_THRESHOLD_RAD_S

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ParameterError(f"pattern={self.pattern!r}; allowed: {', '.join(PATTERNS)}")
        for name in ("tracker_bandwidth_hz", "lpf_factor"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name}={v!r}; allowed: a finite value > 0")
        v = float(self.modal_threshold_rad_s)
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(f"modal_threshold_rad_s={v!r}; allowed: a finite rate >= 0")


@dataclass(frozen=True)
class TransientModel:
    """Matrices and electrostatics of one operating point, as the kernel integrates them."""

    op: OperatingPoint
    minv: NDArray[np.float64] = field(repr=False)
    cmat: NDArray[np.float64] = field(repr=False)
    kel: NDArray[np.float64] = field(repr=False)
    acen: NDArray[np.float64] = field(repr=False)
    gsk: NDArray[np.float64] = field(repr=False)
    com: NDArray[np.float64] = field(repr=False)
    bnd: NDArray[np.float64] = field(repr=False)  # beta / stiffness_ref, per direction
    hg: NDArray[np.float64] = field(repr=False)  # g - d at the static equilibrium, m
    modal_mass: NDArray[np.float64] = field(repr=False)  # CoM modal mass, nondimensional

    @classmethod
    def from_operating_point(cls, op: OperatingPoint) -> TransientModel:
        """Block matrices of the 2n coordinates (p, q) from the eigenvalue model's."""
        n = op.n_modes
        s, d = op.sense, op.drive
        z = np.zeros((n, n))
        mass = np.block([[s.mass, z], [z, d.mass]])
        cp, cq = op.damping
        g = op.gyroscopic
        dev = op.device
        beta = 0.5 * dev.permittivity * dev.electrode_area
        bnd = np.array([beta * s.vdc**2, beta * d.vdc**2]) / op.stiffness_ref
        hg = np.array([dev.gap - s.deflection_m, dev.gap - d.deflection_m])
        mm = np.array([modal_mass_at_com_kg(op, "sense"), modal_mass_at_com_kg(op, "drive")])
        return cls(
            op=op,
            minv=np.linalg.inv(mass),
            cmat=np.block([[cp, z], [z, cq]]),
            kel=np.block([[s.stiffness_elastic, z], [z, d.stiffness_elastic]]),
            acen=np.block([[s.centrifugal, z], [z, d.centrifugal]]),
            gsk=np.block([[z, g], [-g.T, z]]),
            com=np.concatenate([s.com_factor, d.com_factor]),
            bnd=bnd,
            hg=hg,
            modal_mass=mm / op.mass_ref,
        )

    @property
    def n(self) -> int:
        return self.op.n_modes

    def electrostatic_force_n(self, direction: Direction | str, y_m: float) -> float:
        """Dynamic electrostatic force (N) on the CoM at displacement ``y_m`` from equilibrium."""
        i = 0 if Direction(direction) is Direction.SENSE else 1
        return float(
            kern._electrostatic(float(y_m), float(self.bnd[i]), float(self.hg[i]))
            * self.op.stiffness_ref
        )

    def linear_state_matrix(self, omega_rad_s: float) -> NDArray[np.float64]:
        """First-order matrix (4n x 4n) of the equations linearised at rest, constant rate."""
        n2 = 2 * self.n
        w = omega_rad_s * self.op.time_ref_s
        ke = np.zeros((n2, n2))
        for i, sl in enumerate((slice(0, self.n), slice(self.n, n2))):
            c = self.com[sl]
            ke[sl, sl] = 2 * self.bnd[i] / self.hg[i] ** 3 * np.outer(c, c)
        k = self.kel - ke - w * w * self.acen
        a = np.zeros((2 * n2, 2 * n2))
        a[:n2, n2:] = np.eye(n2)
        a[n2:, :n2] = -self.minv @ k
        a[n2:, n2:] = self.minv @ (w * self.gsk - self.cmat)
        return a

    def damping_rate(self) -> NDArray[np.float64]:
        """Envelope decay rate gamma = omega / (2 Q) of each direction's first mode (1/t_ref)."""
        out = []
        for dm, c in zip((self.op.sense, self.op.drive), self.op.damping, strict=True):
            v = _first_mode_vector(dm)
            out.append(0.5 * float(v @ c @ v))
        return np.array(out)


def _first_mode_vector(dm: DirectionModel) -> NDArray[np.float64]:
    from scipy.linalg import eigh

    _, vecs = eigh(dm.stiffness, dm.mass)
    return np.asarray(vecs[:, 0])


@dataclass(frozen=True)
class TransientResult:
    """What ``simulate`` returns; arrays on the output grid (one row per output interval).

    ``lower_hz``/``upper_hz`` are the loops' frequency readings (the mean NCO frequency over
    each interval), ``quasi_static_*`` the eigenfrequencies at the applied rate, and
    ``rate_estimate_rad_s`` their inversion with ``invert_rate_unchecked``.
    ``loop_hz`` holds the same readings in loop order (``axis``: sense, drive; ``whirl``:
    forward, backward; ``modal``: lower, upper at the start), unsorted.
    ``shape_rate_rad_s`` is the rate whose mode shapes the ``modal`` loops used over each
    interval (0: the shapes at rest); NaN for the fixed ``whirl`` and ``axis`` patterns.
    """

    time_s: NDArray[np.float64]
    rate_applied_rad_s: NDArray[np.float64]
    lower_hz: NDArray[np.float64]
    upper_hz: NDArray[np.float64]
    loop_hz: NDArray[np.float64]
    whirl: NDArray[np.int8]
    rate_estimate_rad_s: NDArray[np.float64]
    valid: NDArray[np.bool_]
    quasi_static_lower_hz: NDArray[np.float64]
    quasi_static_upper_hz: NDArray[np.float64]
    amplitude_m: NDArray[np.float64]  # (rows, 2): lower and upper loop, CoM amplitude
    shape_rate_rad_s: NDArray[np.float64]
    pattern: str
    steps: int
    wall_s: float
    dt_s: float


def _patterns(pattern: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(real, imag) of the two loops' mass-normalised (Y, Z) patterns."""
    if pattern == "whirl":
        r = 1.0 / math.sqrt(2.0)
        # Loop 0: forward whirl (whirl sign +1: Y = cos, Z = sin); loop 1: backward.
        return np.array([[r, 0.0], [r, 0.0]]), np.array([[0.0, -r], [0.0, r]])
    return np.array([[1.0, 0.0], [0.0, 1.0]]), np.zeros((2, 2))


def _choose_pattern(op: OperatingPoint, loops: LoopSettings) -> str:
    if loops.pattern != "auto":
        return loops.pattern
    split0 = float(coupled_frequencies(op, 0.0).split_hz)
    return "whirl" if split0 < loops.tracker_bandwidth_hz else "modal"


def _undamped_modes(
    model: TransientModel, omega_rad_s: float
) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Frequencies (1/t_ref) and eigenvectors (4n) of the two lowest undamped modes."""
    n = model.n
    a = model.linear_state_matrix(omega_rad_s)
    a[2 * n :, 2 * n :] = model.minv @ (omega_rad_s * model.op.time_ref_s * model.gsk)
    vals, vecs = np.linalg.eig(a)
    pos = np.flatnonzero(vals.imag > 0)
    pos = pos[np.argsort(vals.imag[pos])][:2]
    return np.asarray(vals[pos].imag), np.asarray(vecs[:, pos])


def _modal_patterns(
    model: TransientModel, omega_rad_s: float, sqm: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mass-normalised (Y, Z) shapes of the lower (loop 0) and upper (loop 1) mode.

    Loop 0's shape has a real positive Y, loop 1's a real positive Z, so that a slowly
    changing rate changes each pattern continuously.
    """
    n = model.n
    _, vecs = _undamped_modes(model, omega_rad_s)
    wre = np.zeros((2, 2))
    wim = np.zeros((2, 2))
    for k in range(2):
        v = vecs[:, k]
        y_c = model.com[:n] @ v[:n]
        z_c = model.com[n : 2 * n] @ v[n : 2 * n]
        eta = np.array([sqm[0] * y_c, sqm[1] * z_c])
        eta = eta / np.linalg.norm(eta)
        eta = eta * np.exp(-1j * np.angle(eta[k]))
        wre[k], wim[k] = eta.real, eta.imag
    return wre, wim


@dataclass
class _ShapeFilter:
    """Adaptive modal filter: the rate whose mode shapes the ``modal`` loops use.

    The rate is the readout's own (never the applied rate), inverted from the loop
    frequencies with the loops' amplitude softening taken off (uncorrected, it pulls the
    split below the linear rest split, by 2.5 Hz at 0.2 um and 10 V / 5 V, and no rate reads
    there) and smoothed over ~5 chunks before the inversion: averaged after it, the noise
    near rest would rectify (the split is quadratic in the rate there). Below the threshold
    the shapes are those at rest, exact at rest; a pattern that followed the noisy estimate
    there would modulate the other mode's leakage into the loop and add frequency noise.
    """

    op: OperatingPoint
    threshold_rad_s: float
    soft_hz: NDArray[np.float64]  # averaging's shift of each loop at its amplitude
    settle_tau: float  # no reading before this time (nondimensional)
    f_hz: NDArray[np.float64]  # smoothed, corrected loop frequencies
    adaptive: bool  # following the estimate (else: the shapes at rest)

    def update(self, t0_tau: float, f_hz: NDArray[np.float64], whirl: float) -> float | None:
        """One chunk's loop frequencies in: the new shape rate (0: at rest), None to keep."""
        if t0_tau < self.settle_tau:
            return None
        self.f_hz += SHAPE_SMOOTHING * (f_hz - self.soft_hz - self.f_hz)
        est, ok = invert_rate_unchecked(self.op, min(self.f_hz), max(self.f_hz), whirl)
        rate = float(est) if bool(ok) else 0.0  # below the rest split: at rest
        # Hysteresis (on at the threshold, off at half of it): no chattering between the two.
        if self.adaptive and abs(rate) < 0.5 * self.threshold_rad_s:
            self.adaptive = False
            return 0.0
        if (self.adaptive or abs(rate) >= self.threshold_rad_s) and bool(ok):
            self.adaptive = True
            return rate
        return None


def _initial_state(
    model: TransientModel,
    omega0: float,
    wre: NDArray[np.float64],
    wim: NDArray[np.float64],
    sqm: NDArray[np.float64],
    target: NDArray[np.float64],
    pattern: str,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """Mechanical state on the loops' eigenmodes at the initial rate, omegas, axis phasors.

    Each loop starts on the eigenmode its pattern projects onto most, scaled so that the
    projection is the loop's amplitude target at phase 0: the loops start locked.
    """
    n = model.n
    w_eig = omega0
    if pattern == "whirl" and abs(omega0) < 1e-3:
        w_eig = 1e-3  # the matched whirl modes are defined by an infinitesimal rate
    # Undamped eigenmodes (the loops cancel the damping).
    vals, vecs = _undamped_modes(model, w_eig)
    x0 = np.zeros(4 * n)
    omegas = np.zeros(2)
    phasors = np.zeros((2, 2), dtype=complex)
    used: set[int] = set()
    for k in range(2):
        best, best_j, best_v = -1.0, -1, np.zeros(1, dtype=complex)
        for j in range(2):
            if j in used:
                continue
            v = vecs[:, j]
            ycm = model.com[:n] @ v[:n]
            zcm = model.com[n : 2 * n] @ v[n : 2 * n]
            ya, za = sqm[0] * ycm, sqm[1] * zcm
            proj = (
                np.conj(wre[k, 0] + 1j * wim[k, 0]) * ya + np.conj(wre[k, 1] + 1j * wim[k, 1]) * za
            )
            norm = math.sqrt(abs(ya) ** 2 + abs(za) ** 2)
            score = abs(proj) / norm
            if score > best:
                best, best_j, best_v = score, j, v * (target[k] / proj)
        used.add(best_j)
        x0 += best_v.real
        omegas[k] = vals[best_j]
        phasors[k] = (
            sqm[0] * (model.com[:n] @ best_v[:n]),
            sqm[1] * (model.com[n : 2 * n] @ best_v[n : 2 * n]),
        )
    return x0, omegas, phasors


def simulate(
    op: OperatingPoint,
    profile: RateProfile,
    duration_s: float,
    *,
    loops: LoopSettings | None = None,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    output_rate_hz: float = 10_000.0,
    temperature_k: float = 300.0,
    thermal: bool = False,
    euler_force: bool = True,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
) -> TransientResult:
    """Integrate the device with its two loops and read the rate as the nodes do.

    Args:
        op: operating point (its ``quality_factor`` sets the damping and the PLL zero).
        profile: applied spin rate against time.
        duration_s: simulated time, s.
        loops: loop settings (amplitudes, bandwidth, pattern).
        steps_per_period: RK4 steps per period of the upper rest frequency.
        output_rate_hz: rows per second of the result (each the mean over its interval).
        temperature_k: temperature of the thermal force, K.
        thermal: add the thermal (Brownian) force.
        euler_force: keep the Euler force of a changing rate.
        seed: seed of the thermal force.
        progress: called with the fraction done after each chunk.
    """
    loops = loops or LoopSettings()
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"duration_s={duration_s!r}; allowed: a finite time > 0 s")
    if thermal and math.isinf(op.quality_factor):
        raise ParameterError("thermal forces need a finite quality_factor (inf has no damping)")
    check_amplitude(op, "sense", loops.amplitude_sense_m)
    check_amplitude(op, "drive", loops.amplitude_drive_m)
    pattern = _choose_pattern(op, loops)
    if pattern == "whirl":
        # Both whirl loops move both axes: their amplitudes add on each.
        both = loops.amplitude_sense_m + loops.amplitude_drive_m
        check_amplitude(op, "sense", both)
        check_amplitude(op, "drive", both)
    model = TransientModel.from_operating_point(op)
    t_ref = op.time_ref_s
    n = model.n
    kind, prm = profile.code()
    omega0 = kern.rate_at(0.0, kind, prm)[0]

    f_top = float(np.max(coupled_frequencies(op, omega0).upper_hz))
    dt_s = 1.0 / (f_top * steps_per_period)
    out_every = max(1, round(1.0 / (output_rate_hz * dt_s)))
    rows = int(duration_s / (dt_s * out_every))
    if rows < 2:
        raise ParameterError(
            f"duration_s={duration_s:g} s gives {rows} output rows; allowed: at least "
            f"{2 * out_every * dt_s:.3g} s at output_rate_hz={output_rate_hz:g}"
        )
    nsteps = rows * out_every
    h = dt_s / t_ref

    sqm = np.sqrt(model.modal_mass)
    threshold = float(loops.modal_threshold_rad_s)
    adaptive = pattern == "modal" and abs(omega0) >= threshold
    if pattern == "modal":
        rest_re, rest_im = _modal_patterns(model, 0.0, sqm)
        wre, wim = _modal_patterns(model, omega0, sqm) if adaptive else (rest_re, rest_im)
        wre, wim = wre.copy(), wim.copy()
    else:
        wre, wim = _patterns(pattern)
    if pattern == "whirl":
        # Per-axis CoM amplitude a gives the projection sqrt(2 m) a on the circular pattern.
        target = np.array([loops.amplitude_sense_m, loops.amplitude_drive_m]) * np.sqrt(
            2.0 * model.modal_mass.mean()
        )
    else:
        target = np.array([loops.amplitude_sense_m, loops.amplitude_drive_m]) * sqm
    x, omegas, phasors = _initial_state(model, omega0, wre, wim, sqm, target, pattern)

    gamma_dir = model.damping_rate()
    gamma = (wre**2 + wim**2) @ gamma_dir
    kp = 2 * math.pi * loops.tracker_bandwidth_hz * t_ref
    b_agc = loops.agc_bandwidth_hz or loops.tracker_bandwidth_hz
    kap_base = 2 * math.pi * b_agc * t_ref
    zero = gamma if loops.pole_zero else 0.1 * gamma
    gains = np.zeros((2, 6))
    ls = np.zeros((2, kern.LOOP_COLUMNS))
    for k in range(2):
        w = omegas[k]
        u0 = 2 * w * gamma[k] * target[k]
        gains[k] = (w, kp, kp * zero[k], u0, 2 * w * kap_base, 2 * w * kap_base * gamma[k])
        ls[k, 1] = w
        ls[k, 3] = target[k]
        ls[k, 6] = u0
    alpha = 1.0 - math.exp(-2 * math.pi * loops.lpf_factor * loops.tracker_bandwidth_hz * dt_s)
    split0 = float(coupled_frequencies(op, 0.0).split_hz)
    f_whirl = min(loops.tracker_bandwidth_hz, max(split0, 1e-3)) / 20.0
    alpha_w = 1.0 - math.exp(-2 * math.pi * f_whirl * dt_s)
    # Whirl detectors start on their mode's phasors, so the first rows already carry them.
    for k in range(2):
        ls[k, 8:12] = phasors[k, 0].real, phasors[k, 0].imag, phasors[k, 1].real, phasors[k, 1].imag
        ls[k, 7] = ls[k, 8] * ls[k, 11] - ls[k, 9] * ls[k, 10]

    if thermal:
        c_phys = model.cmat * op.mass_ref / t_ref  # kg/s
        var = 4 * BOLTZMANN_J_PER_K * temperature_k * c_phys / (2 * dt_s)  # N^2 per step
        chol = np.linalg.cholesky(var + 1e-300 * np.eye(2 * n)) / op.stiffness_ref
    else:
        chol = np.zeros((2 * n, 2 * n))
    kern.seed(int(seed))

    out_tau = np.zeros(rows)
    out_theta = np.zeros((rows, 2))
    out_amp = np.zeros((rows, 2))
    out_whirl = np.zeros((rows, 2))
    out_ycm = np.zeros((rows, 2))
    out_shape = np.full(rows, np.nan)
    chunk_rows = max(1, min(rows, int(0.02 / (dt_s * out_every)) or 1))
    start = time.perf_counter()
    done = 0
    tau = 0.0
    theta_start = ls[:, 0].copy()
    shape_rate = math.nan
    if pattern == "modal":
        rest = (rest_re, rest_im)
        # The loops' own amplitude softening (averaging, on the axis each holds at rest).
        axis_of = np.argmax(rest_re**2 + rest_im**2, axis=1)
        soft_hz = np.array(
            [
                amplitude_frequency_shift_hz(op, ("sense", "drive")[j], target[k] / sqm[j])
                for k, j in enumerate(axis_of)
            ]
        )
        # The loops start on the linear eigenfrequencies and lock onto the ones at their
        # amplitude within a few tracker time constants: the filter reads after that.
        settle_s = 10.0 / (2 * math.pi * min(loops.tracker_bandwidth_hz, b_agc))
        shapes = _ShapeFilter(
            op, threshold, soft_hz, settle_s / t_ref, omegas / (2 * math.pi * t_ref), adaptive
        )
        shape_rate = omega0 if adaptive else 0.0

    def set_shapes(new_re: NDArray[np.float64], new_im: NDArray[np.float64]) -> None:
        """New loop patterns, with the damping-matched PLL zero and AGC feed-forward."""
        wre[...] = new_re
        wim[...] = new_im
        g = (wre**2 + wim**2) @ gamma_dir
        gains[:, 2] = kp * (g if loops.pole_zero else 0.1 * g)
        gains[:, 3] = 2 * gains[:, 0] * g * target
        gains[:, 5] = gains[:, 4] * g

    while done < rows:
        m = min(chunk_rows, rows - done)
        kern.run(
            x, ls, tau, m * out_every, out_every, h, t_ref, n,
            model.minv, model.cmat, model.kel, model.acen, model.gsk, model.com,
            model.bnd, model.hg, kind, prm, 1.0 if euler_force else 0.0,
            2, wre, wim, sqm, target, gains, alpha, alpha_w, chol, bool(thermal),
            out_tau[done : done + m], out_theta[done : done + m], out_amp[done : done + m],
            out_whirl[done : done + m], out_ycm[done : done + m],
        )  # fmt: skip
        tau = float(out_tau[done + m - 1])
        if pattern == "modal":
            out_shape[done : done + m] = shape_rate
            th0 = out_theta[done - 1] if done > 0 else theta_start
            t0 = out_tau[done - 1] if done > 0 else 0.0
            f = (out_theta[done + m - 1] - th0) / (tau - t0) / (2 * math.pi * t_ref)
            new_rate = shapes.update(t0, f, -np.sign(out_whirl[done + m - 1, 0]) or 1.0)
            if new_rate is not None:
                shape_rate = new_rate
                set_shapes(*(_modal_patterns(model, new_rate, sqm) if new_rate else rest))
        done += m
        if progress is not None:
            progress(done / rows)
    wall = time.perf_counter() - start

    t_out = out_tau * t_ref
    theta = np.vstack([theta_start, out_theta])
    tgrid = np.concatenate([[0.0], t_out])
    f_loops = np.diff(theta, axis=0) / np.diff(tgrid)[:, None] / (2 * math.pi)
    t_mid = 0.5 * (tgrid[1:] + tgrid[:-1])
    swap = f_loops[:, 0] > f_loops[:, 1]
    lower = np.where(swap, f_loops[:, 1], f_loops[:, 0])
    upper = np.where(swap, f_loops[:, 0], f_loops[:, 1])
    if pattern == "whirl":
        loop_whirl = np.array([1, -1])
        w_lo = np.where(swap, loop_whirl[1], loop_whirl[0])
    else:
        # Im(conj(P) Q) < 0 for the forward whirl (P = 1, Q = -i).
        det = -np.sign(out_whirl)
        w_lo = np.where(swap, det[:, 1], det[:, 0])
    whirl = np.asarray(np.where(w_lo == 0, 1, w_lo), dtype=np.int8)
    rate_est, valid = invert_rate_unchecked(op, lower, upper, whirl)
    # The rate over each interval (its mean), for the quasi-static reference.
    applied = profile.rate(t_mid)
    qs = coupled_frequencies(op, applied)
    if pattern == "whirl":
        amp = out_amp / np.sqrt(2.0 * model.modal_mass.mean())
    else:
        amp = out_amp / sqm
    amp = np.where(swap[:, None], amp[:, ::-1], amp)
    return TransientResult(
        time_s=t_mid,
        rate_applied_rad_s=applied,
        lower_hz=lower,
        upper_hz=upper,
        loop_hz=f_loops,
        whirl=whirl,
        rate_estimate_rad_s=np.asarray(rate_est),
        valid=np.asarray(valid),
        quasi_static_lower_hz=qs.lower_hz,
        quasi_static_upper_hz=qs.upper_hz,
        amplitude_m=amp,
        shape_rate_rad_s=out_shape,
        pattern=pattern,
        steps=nsteps,
        wall_s=wall,
        dt_s=dt_s,
    )


@dataclass(frozen=True)
class AmplitudeSweep:
    """Rest frequency shifts (Hz) against the carrier amplitude: loops in time, averaging.

    Each shift is from the same loops at ``reference_m`` (which takes the integrator's own
    phase error out, ~1e-7 of the frequency at 100 steps per period); ``reference_hz`` are
    those readings (sense, drive), so ``split_hz`` is the rest split at each amplitude.
    """

    amplitude_m: NDArray[np.float64]
    sense_shift_hz: NDArray[np.float64]
    drive_shift_hz: NDArray[np.float64]
    sense_averaging_hz: NDArray[np.float64]
    drive_averaging_hz: NDArray[np.float64]
    reference_m: float
    reference_hz: NDArray[np.float64]
    wall_s: float

    @property
    def split_hz(self) -> NDArray[np.float64]:
        """Drive minus sense rest frequency (Hz) read at each amplitude."""
        return np.asarray(
            self.reference_hz[1] + self.drive_shift_hz - self.reference_hz[0] - self.sense_shift_hz
        )


def amplitude_sweep(
    op: OperatingPoint,
    amplitudes_m: NDArray[np.float64] | list[float],
    *,
    duration_s: float = 0.15,
    settle_s: float = 0.05,
    steps_per_period: int = 100,
    reference_m: float = 2e-10,
    progress: Callable[[float], None] | None = None,
) -> AmplitudeSweep:
    """Both modes at rest, each held at the amplitude by its own loop, against averaging.

    At rest the two axes are the modes exactly (the gyroscopic coupling is off and each
    axis has its own electrostatic force), so ``axis`` loops read each direction's
    frequency alone: each run lasts ``duration_s`` and its mean after ``settle_s`` (the
    lock-in) is the reading.
    """
    amps = np.asarray(amplitudes_m, dtype=float)
    if amps.ndim != 1 or amps.size == 0:
        raise ParameterError("amplitudes_m: give at least one amplitude")
    if not settle_s < duration_s:
        raise ParameterError(f"settle_s={settle_s:g} s; allowed: below duration_s={duration_s:g}")
    start = time.perf_counter()

    def reading(a: float) -> NDArray[np.float64]:
        loops = LoopSettings(amplitude_sense_m=a, amplitude_drive_m=a, pattern="axis")
        res = simulate(
            op, RateProfile("constant", 0.0), duration_s, loops=loops,
            steps_per_period=steps_per_period, output_rate_hz=2000.0,
        )  # fmt: skip
        return np.asarray(res.loop_hz[res.time_s > settle_s].mean(axis=0))

    ref = reading(reference_m)
    shifts = np.zeros((amps.size, 2))
    for i, a in enumerate(amps):
        shifts[i] = reading(float(a)) - ref
        if progress is not None:
            progress((i + 1) / amps.size)
    return AmplitudeSweep(
        amplitude_m=amps,
        sense_shift_hz=shifts[:, 0],
        drive_shift_hz=shifts[:, 1],
        sense_averaging_hz=np.array([amplitude_frequency_shift_hz(op, "sense", a) for a in amps]),
        drive_averaging_hz=np.array([amplitude_frequency_shift_hz(op, "drive", a) for a in amps]),
        reference_m=reference_m,
        reference_hz=ref,
        wall_s=time.perf_counter() - start,
    )


def free_oscillation_frequencies_hz(
    op: OperatingPoint,
    omega_rad_s: float,
    amplitude_m: float,
    *,
    periods: int = 200,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
) -> NDArray[np.float64]:
    """Frequencies (Hz) of the two lowest modes oscillating freely, measured in time.

    Each mode starts alone on its linear eigenvector (CoM amplitude ``amplitude_m`` on its
    larger axis) with the damping off; after ``periods`` periods its complex amplitude is
    read back by least squares on the same eigenvector, and the frequency is the total phase
    advance over the time. Checks the integrator (and, at large amplitude, the nonlinearity).
    """
    import dataclasses

    op0 = dataclasses.replace(op, quality_factor=math.inf)
    model = TransientModel.from_operating_point(op0)
    n = model.n
    a = model.linear_state_matrix(omega_rad_s)
    vals, vecs = np.linalg.eig(a)
    pos = np.flatnonzero(vals.imag > 0)
    pos = pos[np.argsort(vals.imag[pos])][:2]
    out = np.zeros(2)
    for k, j in enumerate(pos):
        w = vals[j].imag
        v = vecs[:, j]
        ycm = model.com[:n] @ v[:n]
        zcm = model.com[n : 2 * n] @ v[n : 2 * n]
        v = v * (amplitude_m / max(abs(ycm), abs(zcm)))
        x = v.real.copy()
        period = 2 * math.pi / w
        nsteps = periods * steps_per_period
        h = period * periods / nsteps
        ls = np.zeros((0, kern.LOOP_COLUMNS))
        empty2 = np.zeros((0, 2))
        kern.run(
            x, ls, 0.0, nsteps, nsteps, h, op.time_ref_s, n,
            model.minv, model.cmat, model.kel, model.acen, model.gsk, model.com,
            model.bnd, model.hg, kern.PROFILE_CONSTANT, np.array([omega_rad_s]), 0.0,
            0, empty2, empty2, np.ones(2), np.zeros(0), np.zeros((0, 6)), 0.0, 0.0,
            np.zeros((2 * n, 2 * n)), False,
            np.zeros(1), np.zeros((1, 0)), np.zeros((1, 0)), np.zeros((1, 0)), np.zeros((1, 2)),
        )  # fmt: skip
        # x = Re[v c]: solve for c = c_r + i c_i (least squares on the 4n components).
        basis = np.column_stack([v.real, -v.imag])
        cr, ci = np.linalg.lstsq(basis, x, rcond=None)[0]
        phase = math.atan2(ci, cr)
        total = 2 * math.pi * periods + phase
        # Phase wraps to (-pi, pi]: the integrator's error is far below a period.
        out[k] = total / (period * periods) / (2 * math.pi * op.time_ref_s)
    return out


def readout_response(
    frequency_hz: NDArray[np.float64] | float,
    tracker_bandwidth_hz: float,
    lpf_factor: float = 20.0,
) -> NDArray[np.complex128]:
    """Transfer function of the loop readout, eigenfrequency -> NCO frequency (complex).

    With the PLL's zero on the mechanical pole the resonator's phase cancels and the loop is
    K / s (K = 2 pi B) behind the demodulator's first-order low-pass of corner lpf_factor B:
    H = K w_l / (s^2 + w_l s + K w_l). For lpf_factor -> inf this is the measurement model's
    first-order tracker 1 / (1 + s / (2 pi B)).
    """
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    k = 2 * np.pi * tracker_bandwidth_hz
    wl = k * lpf_factor
    return np.asarray(k * wl / (s * s + wl * s + k * wl))
