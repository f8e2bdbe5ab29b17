"""Closed-form inversion from the two modal frequencies to the spin rate, and mode matching.

The split relation C4^2 (x2 - x1)^2 = d0 + d1 u + d2 u^2 (x = nondimensional omega^2,
u = nondimensional Omega^2) is solved for u with the root -2c / (b + sqrt(b^2 - 4ac)).
d0 = (m_p k_q - m_q k_p)^2 exactly and x2 - x1 = (w2 - w1)(w2 + w1), so no step subtracts
two large, nearly equal numbers. The sign comes from the lower mode's whirl.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from .errors import InversionError, ParameterError, PullInError
from .gyroscopic import coupled_frequencies, instability_region
from .modes import Direction
from .numerics import PAIR_ULPS, coefficient_resolution
from .parameters import DeviceParameters, check_finite
from .reduced import OperatingPoint

__all__ = [
    "invert_rate",
    "invert_rate_unchecked",
    "invert_rate_scalar",
    "rate_noise_gain_rad_s_per_hz",
    "rate_tolerance_rad_s",
    "match_drive_voltage",
    "match_sense_voltage",
    "mode_matched_point",
    "DEFAULT_SUM_TOLERANCE",
]

DEFAULT_SUM_TOLERANCE = 1e-3


def _as_freqs(
    lower_hz: ArrayLike, upper_hz: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    lo = np.asarray(lower_hz, dtype=float)
    hi = np.asarray(upper_hz, dtype=float)
    for name, arr in (("lower_hz", lo), ("upper_hz", hi)):
        bad = ~np.isfinite(arr) | (arr <= 0)
        if np.any(bad):
            value = float(np.asarray(arr)[bad].flat[0])
            raise InversionError(f"{name}={value!r} Hz; allowed: a finite frequency > 0 Hz")
    shape = np.broadcast(lo, hi).shape
    below = np.broadcast_to(hi < lo, shape)
    if np.any(below):
        i = int(np.flatnonzero(below.ravel())[0])
        raise InversionError(
            f"upper_hz={float(np.broadcast_to(hi, shape).flat[i])!r} Hz is below "
            f"lower_hz={float(np.broadcast_to(lo, shape).flat[i])!r} Hz; "
            "allowed: upper_hz >= lower_hz"
        )
    return lo, hi


def invert_rate_unchecked(
    op: OperatingPoint,
    lower_hz: ArrayLike,
    upper_hz: ArrayLike,
    whirl: ArrayLike = 1,
    *,
    sum_tolerance: float = DEFAULT_SUM_TOLERANCE,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Vectorised inversion without raising: (rate_rad_s, valid).

    ``valid`` is False where no rate produces the pair (split below the zero-rate split by
    more than the round-off bands of ``model.numerics``, a sum that disagrees with the sum
    relation by more than ``sum_tolerance``, non-finite input); the rate there is 0. A pair
    within the pair's own round-off (3 ulp of upper_hz) of the zero-rate split reads 0; one
    below it by up to that plus the coefficients' round-off (256 eps of m_p k_q + m_q k_p)
    reads 0 too: it is a pair at rest from a machine whose last bits differ.
    """
    c = op.coefficients
    t = op.time_ref_s
    lo = np.asarray(lower_hz, dtype=float)
    hi = np.asarray(upper_hz, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        k = 2 * math.pi * t
        # (hi - lo) is exact for close frequencies; never subtract the squares.
        dx = (k * (hi - lo)) * (k * (hi + lo))
        sum_meas = (k * lo) ** 2 + (k * hi) ** 2
        c4dx = c.c4 * dx
        a0 = abs(c.delta0)
        gap = a0 - c4dx  # > 0: the split is below the zero-rate split
        cc = gap * (a0 + c4dx)  # d0 - C4^2 dx^2, factored
        b = c.d1
        disc = b * b - 4 * c.d2 * cc
        u = -2 * cc / (b + np.sqrt(disc))
        rest_band = c.c4 * ((PAIR_ULPS * k * np.spacing(np.abs(hi))) * (k * (hi + lo)))
        at_rest = np.abs(gap) <= rest_band
        u = np.where(at_rest, 0.0, u)
        # Consistency with the sum relation x1 + x2 = C2(u) / C4.
        sum_model = (c.c20 + c.c21 * u) / c.c4
        rel = np.abs(sum_meas - sum_model) / sum_model
    valid = (
        np.isfinite(lo)
        & np.isfinite(hi)
        & (lo > 0)
        & (hi >= lo)
        & (disc >= 0)
        & (gap <= rest_band + c.detuning_resolution)
        & ((u >= 0) | (gap > 0))
        & (rel <= sum_tolerance)
    )
    rate = np.sqrt(np.where(valid, np.maximum(u, 0.0), 0.0)) / t
    sign = np.sign(np.asarray(whirl, dtype=float)) * math.copysign(1.0, c.g)
    return np.asarray(np.where(valid, rate * np.where(sign == 0, 1.0, sign), 0.0)), np.asarray(
        valid
    )


def invert_rate_scalar(
    op: OperatingPoint,
    lower_hz: float,
    upper_hz: float,
    whirl: float = 1,
    *,
    sum_tolerance: float = DEFAULT_SUM_TOLERANCE,
) -> tuple[float, bool]:
    """``invert_rate_unchecked`` for one pair, in plain floats: (rate_rad_s, valid).

    The same operations in the same order as the vectorised form (IEEE arithmetic rounds
    each identically), so the result is bit for bit the same; a node's per-sample hot path
    uses it because numpy on one-element arrays costs ten times more than the arithmetic.
    """
    c = op.coefficients
    t = op.time_ref_s
    lo = float(lower_hz)
    hi = float(upper_hz)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0 and hi >= lo):
        return 0.0, False
    k = 2 * math.pi * t
    dx = (k * (hi - lo)) * (k * (hi + lo))
    klo, khi = k * lo, k * hi
    sum_meas = klo * klo + khi * khi
    c4dx = c.c4 * dx
    a0 = abs(c.delta0)
    gap = a0 - c4dx
    cc = gap * (a0 + c4dx)
    b = c.d1
    disc = b * b - 4 * c.d2 * cc
    if not disc >= 0:
        return 0.0, False
    denom = b + math.sqrt(disc)
    if denom == 0:
        return 0.0, False
    u = -2 * cc / denom
    rest_band = c.c4 * ((PAIR_ULPS * k * math.ulp(abs(hi))) * (k * (hi + lo)))
    if abs(gap) <= rest_band:
        u = 0.0
    sum_model = (c.c20 + c.c21 * u) / c.c4
    rel = abs(sum_meas - sum_model) / sum_model
    if not (
        gap <= rest_band + c.detuning_resolution and (u >= 0 or gap > 0) and rel <= sum_tolerance
    ):
        return 0.0, False
    rate = math.sqrt(max(u, 0.0)) / t
    w = float(whirl)
    sign = (0.0 if w == 0 else math.copysign(1.0, w)) * math.copysign(1.0, c.g)
    return rate * (1.0 if sign == 0 else sign), True


def invert_rate(
    op: OperatingPoint,
    lower_hz: ArrayLike,
    upper_hz: ArrayLike,
    whirl: ArrayLike = 1,
    *,
    sum_tolerance: float = DEFAULT_SUM_TOLERANCE,
) -> NDArray[np.float64]:
    """Spin rate (rad/s) from the lower and upper modal frequencies (Hz), vectorised.

    Args:
        op: the operating point the frequencies were measured at (single-mode model).
        lower_hz, upper_hz: modal frequencies, Hz.
        whirl: whirl sign of the lower mode (+1 / -1); it gives the rate's sign.
        sum_tolerance: relative disagreement with the sum relation x1 + x2 = C2 / C4
            beyond which the pair is refused.

    Raises:
        InversionError: naming the first pair that no spin rate of this device produces.
    """
    lo, hi = _as_freqs(lower_hz, upper_hz)
    w = np.asarray(whirl, dtype=float)
    if not np.all(np.isin(w, (-1.0, 0.0, 1.0))):
        raise InversionError(f"whirl={w.flat[0]!r}; allowed: 1 or -1")
    check_finite("sum_tolerance", sum_tolerance, positive=True)
    rate, valid = invert_rate_unchecked(op, lo, hi, w, sum_tolerance=sum_tolerance)
    if not np.all(valid):
        shape = np.broadcast(lo, hi).shape
        i = int(np.flatnonzero(~np.broadcast_to(valid, shape).ravel())[0])
        flo = float(np.broadcast_to(lo, shape).flat[i])
        fhi = float(np.broadcast_to(hi, shape).flat[i])
        zero = coupled_frequencies(op, 0.0)
        raise InversionError(
            f"lower_hz={flo:.9g}, upper_hz={fhi:.9g}: no spin rate produces this pair at "
            f"vdc_drive={op.vdc_drive:g} V, vdc_sense={op.vdc_sense:g} V; allowed: a split of at "
            f"least {float(zero.split_hz):.6g} Hz around {float(zero.lower_hz):.6g} and "
            f"{float(zero.upper_hz):.6g} Hz that satisfies the sum relation"
        )
    return rate


def rate_noise_gain_rad_s_per_hz(op: OperatingPoint, omega_rad_s: ArrayLike) -> NDArray[np.float64]:
    """|d omega / d split|: rad/s of estimate error per Hz of split error (inverse split slope)."""
    from .gyroscopic import split_slope_hz_per_rad_s

    slope = np.abs(split_slope_hz_per_rad_s(op, omega_rad_s))
    with np.errstate(divide="ignore", over="ignore"):
        return np.asarray(np.where(slope > 0, 1.0 / slope, np.inf))


def rate_tolerance_rad_s(
    op: OperatingPoint,
    lower_hz: ArrayLike,
    upper_hz: ArrayLike,
    whirl: ArrayLike = 1,
    *,
    rtol: float,
) -> NDArray[np.float64]:
    """How far the estimate of each pair moves when its frequencies move by ``rtol`` relative.

    The largest |change| of ``invert_rate_unchecked`` over the pair widened and narrowed by
    rtol upper_hz on each side: the noise gain at the pair's rate, and, near zero rate of a
    mismatched device (where the estimate goes as the square root of the split), the whole
    estimate. Tests compare results across machines with it (docs/testing.md).
    """
    lo = np.asarray(lower_hz, dtype=float)
    hi = np.asarray(upper_hz, dtype=float)
    d = check_finite("rtol", rtol, positive=True) * np.abs(hi)
    r0, _ = invert_rate_unchecked(op, lo, hi, whirl)
    wide, _ = invert_rate_unchecked(op, lo - d, hi + d, whirl)
    narrow, ok = invert_rate_unchecked(op, lo + d, np.maximum(hi - d, lo + d), whirl)
    return np.asarray(
        np.maximum(np.abs(wide - r0), np.where(ok, np.abs(narrow - r0), np.abs(wide) + np.abs(r0)))
    )


def _first_uncoupled_hz(op: OperatingPoint, direction: Direction) -> float:
    return float(op.uncoupled_frequencies_hz(direction)[0])


def _match(
    device: DeviceParameters,
    fixed_v: float,
    fixed: Direction,
    n_modes: int,
) -> float:
    """Bias of the other direction that makes the first uncoupled frequencies equal."""
    tuned = Direction.DRIVE if fixed is Direction.SENSE else Direction.SENSE
    kw_fixed = "vdc_sense" if fixed is Direction.SENSE else "vdc_drive"
    kw_tuned = "vdc_drive" if fixed is Direction.SENSE else "vdc_sense"
    base = OperatingPoint(device, n_modes=n_modes).with_bias(**{kw_fixed: fixed_v})
    target = _first_uncoupled_hz(base, fixed)
    tuned_model = base.drive if tuned is Direction.DRIVE else base.sense
    vpi = tuned_model.pull_in_v

    def gap(v: float) -> float:
        return _first_uncoupled_hz(base.with_bias(**{kw_tuned: v}), tuned) - target

    g0 = gap(0.0)
    # Within the frequencies' round-off (model.numerics) of a match at zero bias, the match
    # is zero bias: the decision does not hang on the last bit of either frequency.
    tolerance_hz = coefficient_resolution(target)
    if -tolerance_hz <= g0 <= 0.0:
        return 0.0
    if g0 < 0:
        unbiased = target + g0
        fixed_model = base.sense if fixed is Direction.SENSE else base.drive
        needed = _bias_for_frequency(base, fixed, kw_fixed, unbiased, fixed_model.pull_in_v)
        raise ParameterError(
            f"{kw_fixed}={fixed_v:.12g} V leaves the {fixed.value} frequency at {target:.9g} Hz, "
            f"{-g0:.3g} Hz above the unbiased {tuned.value} frequency {unbiased:.9g} Hz "
            f"(tolerance {tolerance_hz:.2g} Hz); bias can only lower a "
            f"frequency, so no {kw_tuned} matches it; allowed: {kw_fixed} >= {needed!r} V "
            f"({needed - fixed_v:.3g} V more)"
        )
    hi = vpi * (1 - 1e-12)
    return float(brentq(gap, 0.0, hi, xtol=1e-13, rtol=1e-15, maxiter=200))


def _bias_for_frequency(
    base: OperatingPoint, direction: Direction, kw: str, target_hz: float, pull_in_v: float
) -> float:
    """Bias of one direction that lowers its first frequency to ``target_hz`` (V)."""

    def gap(v: float) -> float:
        return _first_uncoupled_hz(base.with_bias(**{kw: v}), direction) - target_hz

    v0 = float(getattr(base, kw))
    hi = pull_in_v * (1 - 1e-12)
    if gap(hi) > 0:
        return hi
    return float(brentq(gap, v0, hi, xtol=1e-13, rtol=1e-15, maxiter=200))


def match_drive_voltage(device: DeviceParameters, vdc_sense: float, n_modes: int = 1) -> float:
    """Drive bias (V) that tunes the drive frequency onto the sense frequency at this sense bias."""
    OperatingPoint(device, vdc_sense=vdc_sense, n_modes=n_modes)  # validates, incl. pull-in
    return _match(device, vdc_sense, Direction.SENSE, n_modes)


def match_sense_voltage(device: DeviceParameters, vdc_drive: float, n_modes: int = 1) -> float:
    """Sense bias (V) that tunes the sense frequency onto the drive frequency at this drive bias."""
    OperatingPoint(device, vdc_drive=vdc_drive, n_modes=n_modes)
    return _match(device, vdc_drive, Direction.DRIVE, n_modes)


def mode_matched_point(
    device: DeviceParameters | None = None,
    *,
    vdc_sense: float | None = None,
    vdc_drive: float | None = None,
    n_modes: int = 1,
    quality_factor: float = math.inf,
) -> OperatingPoint:
    """Operating point with matched modes, given exactly one of the two biases."""
    device = device or DeviceParameters()
    if (vdc_sense is None) == (vdc_drive is None):
        raise ParameterError("give exactly one of vdc_sense or vdc_drive to match the modes")
    if vdc_sense is not None:
        vd = match_drive_voltage(device, vdc_sense, n_modes)
        return OperatingPoint(device, vd, vdc_sense, n_modes, quality_factor)
    assert vdc_drive is not None
    vs = match_sense_voltage(device, vdc_drive, n_modes)
    return OperatingPoint(device, vdc_drive, vs, n_modes, quality_factor)


__all__ += ["PullInError", "instability_region"]
