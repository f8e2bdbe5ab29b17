"""The noise budget from physics: each error source's share of the rate error, predicted.

At an operating point and a rate Omega (default 10 rad/s) every source is carried to the
estimate linearly, through the same closed forms the simulator and the estimator use:

* the estimate's sensitivity to each tracker's frequency (rad/s per Hz), to each single-mode
  stiffness, hence to each bias voltage (``dk/dV``) and to temperature (``dk/dT``), by
  central differences of ``frequency_pair_scalar`` and ``invert_rate_scalar``;
* a white source of one-sided density S gives the IEEE Std 952 angle random walk
  N = sqrt(g^2 S / 2) (sigma(tau) = N / sqrt(tau)); a 1/f source with the Allan floor F gives
  the bias instability B = g F / 0.664; a random walk of density K_x gives K = g K_x
  (sigma(tau) = K sqrt(tau / 3)); independent sources add in quadrature.

The temperature terms are deterministic and reported as coefficients (uncompensated): the
rate error per kelvin at Omega, the scale factor's change per kelvin, and the dead band, the
rate whose Coriolis split equals the rest split that one kelvin reopens.

Near mode matching at exactly zero rate the response to a stiffness error is not linear
(the split there is |detuning|): the budget holds at rates where the Coriolis split
dominates the detuning the sources cause, which 10 rad/s is for the defaults. Below that the
estimate rectifies the detuning: ``rest_split_std_hz`` and ``zero_rate_rectification_rad_s``
(``sensor.rectification``, at the sample rate) give its size, the step of the mean estimate
across zero rate.

Acceleration (``model.acceleration``; device axes axial, sense, drive; a specific force as
an accelerometer reads it): ``g_sensitivity_rad_s_per_m_s2`` is the first-order rate error
per m/s^2 at Omega, the analytic dk/df carried through the same central differences;
``g2_sensitivity_rad_s_per_m2_s4`` the even part of the exact re-solve at +/- 1 g,
(e(+g) + e(-g)) / (2 g^2), None where a pair at +/- 1 g has no rate; and
``g_dead_band_rad_s_per_m_s2`` the zero-rate dead band, the rate whose Coriolis split equals
the rest split that 1 m/s^2 reopens; ``g_rate_error_at_1g_rad_s`` the exact re-solve's
[e(+g), e(-g)]. Near mode matching the reopened split enters the rate error squared, so at
10 rad/s the even (g^2) term dominates at 1 g and the first-order term holds only for
|f| well below 1 g (at the default point the odd part of e changes sign by 1 g); at zero
rate the error is the dead band times |f| (not linear: V-shaped).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..model.acceleration import (
    DEVICE_AXES,
    STANDARD_GRAVITY_M_S2,
    acceleration_derivatives,
    rate_error_rad_s,
)
from ..model.averaging import (
    amplitude_frequency_shift_hz,
    amplitude_frequency_shift_hz_per_m,
    amplitude_rate_error_rad_s,
)
from ..model.errors import ParameterError
from ..model.gyroscopic import frequency_pair_scalar
from ..model.inversion import invert_rate_scalar
from ..model.reduced import OperatingPoint
from ..model.thermal import SILICON, ThermalProperties
from .errors import FLICKER_FLOOR_PER_VARIANCE, build_error_model
from .grades import arw_deg_per_sqrt_h, bias_deg_per_h, grade
from .noise import NoiseSettings
from .rectification import rest_split_std_hz, zero_rate_rectification_rad_s
from .temperature import TemperatureSettings
from .three_axis import AxesSetup

__all__ = [
    "ACCELERATION_KEYS",
    "DEFAULT_RATE_RAD_S",
    "FLICKER_ALLAN_FACTOR",
    "Budget",
    "BudgetTerm",
    "budget",
    "budget_of",
    "cross_axis",
]

DEFAULT_RATE_RAD_S = 10.0
DEFAULT_SAMPLE_RATE_HZ = 200.0
MIN_RATE_RAD_S = 0.01
# IEEE Std 952: a 1/f rate noise of coefficient B has the Allan floor sqrt(2 ln 2 / pi) B.
FLICKER_ALLAN_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
_F_STEP_HZ = 1e-4
_K_STEP_REL = 1e-8
_T_STEP_K = 0.05
_CROSS_STEP_RAD_S = 1.0
# The acceleration entries of the budget, each per device axis (``DEVICE_AXES``).
ACCELERATION_KEYS = (
    "g_sensitivity_rad_s_per_m_s2",
    "g2_sensitivity_rad_s_per_m2_s4",
    "g_dead_band_rad_s_per_m_s2",
    "g_rate_error_at_1g_rad_s",
)


@dataclass(frozen=True)
class BudgetTerm:
    """One source's contribution (all in rad/s units of the rate)."""

    name: str
    arw_rad_s_per_sqrt_hz: float = 0.0
    bias_instability_rad_s: float = 0.0
    rate_random_walk_rad_s_per_sqrt_s: float = 0.0

    def allan_variance_at_1s(self) -> float:
        """sigma^2(1 s) of this term alone: N^2 + (0.664 B)^2 + K^2 / 3."""
        return (
            self.arw_rad_s_per_sqrt_hz**2
            + (FLICKER_ALLAN_FACTOR * self.bias_instability_rad_s) ** 2
            + self.rate_random_walk_rad_s_per_sqrt_s**2 / 3.0
        )

    def as_dict(self) -> dict[str, float | str]:
        return {
            "name": self.name,
            "arw_rad_s_per_sqrt_hz": self.arw_rad_s_per_sqrt_hz,
            "bias_instability_rad_s": self.bias_instability_rad_s,
            "rate_random_walk_rad_s_per_sqrt_s": self.rate_random_walk_rad_s_per_sqrt_s,
        }


@dataclass(frozen=True)
class Budget:
    """The predicted noise of the sensor at one operating point and rate."""

    rate_rad_s: float
    terms: tuple[BudgetTerm, ...]
    rate_error_temperature_coefficient_rad_s_per_k: float
    scale_factor_temperature_coefficient_ppm_per_k: float
    dead_band_rad_s_per_k: float
    sensitivities: dict[str, float] = field(default_factory=dict)
    amplitude: dict[str, dict[str, float]] = field(default_factory=dict)
    acceleration: dict[str, dict[str, Any]] = field(default_factory=dict)
    rest_split_std_hz: float = 0.0
    zero_rate_rectification_rad_s: float = 0.0

    @property
    def arw_rad_s_per_sqrt_hz(self) -> float:
        return math.sqrt(sum(t.arw_rad_s_per_sqrt_hz**2 for t in self.terms))

    @property
    def bias_instability_rad_s(self) -> float:
        return math.sqrt(sum(t.bias_instability_rad_s**2 for t in self.terms))

    @property
    def rate_random_walk_rad_s_per_sqrt_s(self) -> float:
        return math.sqrt(sum(t.rate_random_walk_rad_s_per_sqrt_s**2 for t in self.terms))

    @property
    def dominant(self) -> str:
        """The source with the largest share of the Allan variance at tau = 1 s."""
        return max(self.terms, key=lambda t: t.allan_variance_at_1s()).name

    def shares(self) -> dict[str, float]:
        """Each source's fraction of the Allan variance at tau = 1 s."""
        total = sum(t.allan_variance_at_1s() for t in self.terms)
        return {t.name: (t.allan_variance_at_1s() / total if total else 0.0) for t in self.terms}

    @property
    def grade(self) -> str:
        return grade(
            arw_deg_per_sqrt_h(self.arw_rad_s_per_sqrt_hz),
            bias_deg_per_h(self.bias_instability_rad_s),
        )

    def as_dict(self) -> dict[str, Any]:
        """The ``cberb budget`` JSON."""
        return {
            "rate_rad_s": self.rate_rad_s,
            "terms": [t.as_dict() for t in self.terms],
            "arw_rad_s_per_sqrt_hz": self.arw_rad_s_per_sqrt_hz,
            "arw_deg_per_sqrt_h": arw_deg_per_sqrt_h(self.arw_rad_s_per_sqrt_hz),
            "bias_instability_rad_s": self.bias_instability_rad_s,
            "bias_instability_deg_per_h": bias_deg_per_h(self.bias_instability_rad_s),
            "rate_random_walk_rad_s_per_sqrt_s": self.rate_random_walk_rad_s_per_sqrt_s,
            "rate_error_temperature_coefficient_rad_s_per_k": (
                self.rate_error_temperature_coefficient_rad_s_per_k
            ),
            "scale_factor_temperature_coefficient_ppm_per_k": (
                self.scale_factor_temperature_coefficient_ppm_per_k
            ),
            "dead_band_rad_s_per_k": self.dead_band_rad_s_per_k,
            "rest_split_std_hz": self.rest_split_std_hz,
            "zero_rate_rectification_rad_s": self.zero_rate_rectification_rad_s,
            "dominant": self.dominant,
            "shares_at_1s": self.shares(),
            "grade": self.grade,
            "sensitivities": dict(self.sensitivities),
            "amplitude_frequency_shift_hz": self.amplitude.get("frequency_shift_hz", {}),
            "amplitude_frequency_shift_hz_per_m": self.amplitude.get(
                "frequency_shift_hz_per_m", {}
            ),
            "amplitude_rate_error_rad_s_per_m": self.amplitude.get("rate_error_rad_s_per_m", {}),
            **{key: dict(self.acceleration.get(key, {})) for key in ACCELERATION_KEYS},
        }


class _Linear:
    """The estimate as a function of the perturbations, for central differences."""

    def __init__(self, op: OperatingPoint, rate_rad_s: float) -> None:
        self.op = op
        self.c = op.coefficients
        self.rate = rate_rad_s
        self.whirl = 1.0 if rate_rad_s * self.c.g >= 0 else -1.0

    def estimate(
        self,
        *,
        rate: float | None = None,
        dk_p: float = 0.0,
        dk_q: float = 0.0,
        df_lo: float = 0.0,
        df_hi: float = 0.0,
    ) -> float:
        w = self.rate if rate is None else rate
        c = self.c
        pair = frequency_pair_scalar(c, self.op.time_ref_s, w, c.k_p + dk_p, c.k_q + dk_q)
        if pair is None:
            raise ParameterError(f"omega={w:g} rad/s is not a stable rate at this operating point")
        lo, hi = pair[0] + df_lo, pair[1] + df_hi
        if lo > hi:
            lo, hi = hi, lo
        est, ok = invert_rate_scalar(self.op, lo, hi, self.whirl)
        if not ok:
            raise ParameterError(
                f"omega={w:g} rad/s: the perturbed pair has no rate; choose a rate further "
                "from zero (--omega)"
            )
        return est

    def d(self, name: str, step: float, **base: float) -> float:
        plus = self.estimate(**{**base, name: base.get(name, 0.0) + step})
        minus = self.estimate(**{**base, name: base.get(name, 0.0) - step})
        return (plus - minus) / (2.0 * step)


def budget_of(
    values: Mapping[str, Any],
    *,
    op: OperatingPoint | None = None,
    rate_rad_s: float = DEFAULT_RATE_RAD_S,
) -> Budget:
    """:func:`budget` of a set of gyro_sim setting values: their noise, thermal and
    temperature parts at their operating point (or at ``op``, one gyro of a unit).

    Raises:
        ParameterError: as :func:`budget`, or values that give no operating point.
    """
    from .settings import noise_from, operating_point_from, temperature_from, thermal_from

    return budget(
        operating_point_from(values) if op is None else op,
        noise_from(values),
        thermal=thermal_from(values),
        temperature=temperature_from(values),
        rate_rad_s=rate_rad_s,
        sample_rate_hz=float(values.get("publish_rate", DEFAULT_SAMPLE_RATE_HZ)),
    )


def budget(
    op: OperatingPoint,
    noise: NoiseSettings,
    *,
    thermal: ThermalProperties = SILICON,
    temperature: TemperatureSettings | None = None,
    rate_rad_s: float = DEFAULT_RATE_RAD_S,
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ,
) -> Budget:
    """Each source's predicted ARW, bias instability and rate random walk at this point.

    ``sample_rate_hz`` only enters the zero-rate terms (``sensor.rectification``): the
    bias references' white noise opens a rest split per sample, of variance growing with it.

    Raises:
        ParameterError: a rate that is not finite, not stable, or so close to zero that the
            perturbed pair has no rate; a carrier amplitude too large for the gap.
    """
    if not (math.isfinite(rate_rad_s) and abs(rate_rad_s) >= MIN_RATE_RAD_S):
        raise ParameterError(
            f"omega={rate_rad_s!r} rad/s; allowed: a finite rate, |omega| >= "
            f"{MIN_RATE_RAD_S:g} rad/s (the budget is linear about a rate, and at rest near "
            "mode matching the response is not)"
        )
    temperature = temperature if temperature is not None else TemperatureSettings()
    em = build_error_model(op, noise, thermal, temperature)
    lin = _Linear(op, rate_rad_s)
    g_lo = lin.d("df_lo", _F_STEP_HZ)
    g_hi = lin.d("df_hi", _F_STEP_HZ)
    g_kp = lin.d("dk_p", _K_STEP_REL * abs(lin.c.k_p))
    g_kq = lin.d("dk_q", _K_STEP_REL * abs(lin.c.k_q))
    g_vs = g_kp * em.dk_p_dv_per_v
    g_vd = g_kq * em.dk_q_dv_per_v
    g_t = g_kp * em.dk_p_dt_per_k + g_kq * em.dk_q_dt_per_k

    on = noise.enabled
    n_r = noise.white_noise_hz_per_sqrt_hz if on else 0.0
    s_lo, s_hi = em.brownian_lower_hz2_per_hz, em.brownian_upper_hz2_per_hz
    if noise.bias_reference_shared:
        g_v = abs(g_vs + g_vd)
    else:
        g_v = math.hypot(g_vs, g_vd)
    terms = (
        BudgetTerm(
            "thermomechanical",
            arw_rad_s_per_sqrt_hz=math.sqrt((g_lo**2 * s_lo + g_hi**2 * s_hi) / 2.0),
        ),
        BudgetTerm("readout", arw_rad_s_per_sqrt_hz=n_r * math.sqrt((g_lo**2 + g_hi**2) / 2.0)),
        BudgetTerm(
            "bias_voltage_white",
            arw_rad_s_per_sqrt_hz=(noise.bias_noise_v_per_sqrt_hz if on else 0.0)
            * g_v
            / math.sqrt(2.0),
        ),
        BudgetTerm(
            "bias_voltage_flicker",
            bias_instability_rad_s=(noise.bias_flicker_v if on else 0.0)
            * g_v
            / FLICKER_ALLAN_FACTOR,
        ),
        BudgetTerm(
            "bias_voltage_drift",
            rate_random_walk_rad_s_per_sqrt_s=(noise.bias_drift_v_per_sqrt_s if on else 0.0) * g_v,
        ),
        BudgetTerm(
            "frequency_drift",
            rate_random_walk_rad_s_per_sqrt_s=(noise.drift_hz_per_sqrt_s if on else 0.0)
            * abs(g_lo + g_hi),
        ),
    )

    # Temperature (uncompensated): the scale factor at T_ref -/+ dT, and the rest split.
    def scale_factor(dt: float) -> float:
        h = max(1e-6, 1e-6 * abs(rate_rad_s))
        kp, kq = em.dk_p_dt_per_k * dt, em.dk_q_dt_per_k * dt
        up = lin.estimate(rate=rate_rad_s + h, dk_p=kp, dk_q=kq)
        down = lin.estimate(rate=rate_rad_s - h, dk_p=kp, dk_q=kq)
        return (up - down) / (2.0 * h)

    sf0 = scale_factor(0.0)
    sf_tc = (scale_factor(_T_STEP_K) - scale_factor(-_T_STEP_K)) / (2.0 * _T_STEP_K) / sf0 * 1e6
    c = op.coefficients
    rest0 = frequency_pair_scalar(c, op.time_ref_s, 0.0, c.k_p, c.k_q)
    rest1 = frequency_pair_scalar(
        c, op.time_ref_s, 0.0, c.k_p + em.dk_p_dt_per_k, c.k_q + em.dk_q_dt_per_k
    )
    matched = abs(c.g) / (2.0 * math.pi * math.sqrt(c.m_p * c.m_q))
    if rest0 is None or rest1 is None:
        dead_band = math.nan
    else:
        dead_band = abs((rest1[1] - rest1[0]) - (rest0[1] - rest0[0])) / matched
    # Amplitude: the vibration's electrostatic softening (first-order averaging) at each
    # carrier amplitude, and the rate error per metre of amplitude-control error.
    amp: dict[str, dict[str, float]] = {
        "frequency_shift_hz": {},
        "frequency_shift_hz_per_m": {},
        "rate_error_rad_s_per_m": {},
    }
    for d, x0 in (("drive", noise.amplitude_drive_m), ("sense", noise.amplitude_sense_m)):
        amp["frequency_shift_hz"][d] = amplitude_frequency_shift_hz(op, d, x0)
        amp["frequency_shift_hz_per_m"][d] = amplitude_frequency_shift_hz_per_m(op, d, x0)
        amp["rate_error_rad_s_per_m"][d] = amplitude_rate_error_rad_s(op, rate_rad_s, d, x0, 1.0)
    rest_kw: dict[str, Any] = {
        "thermal": thermal,
        "temperature": temperature,
        "sample_rate_hz": sample_rate_hz,
    }
    return Budget(
        rest_split_std_hz=rest_split_std_hz(op, noise, **rest_kw),
        zero_rate_rectification_rad_s=zero_rate_rectification_rad_s(op, noise, **rest_kw),
        acceleration=_acceleration_terms(op, rate_rad_s, g_kp, g_kq, matched),
        amplitude=amp,
        rate_rad_s=rate_rad_s,
        terms=terms,
        rate_error_temperature_coefficient_rad_s_per_k=g_t,
        scale_factor_temperature_coefficient_ppm_per_k=sf_tc,
        dead_band_rad_s_per_k=dead_band,
        sensitivities={
            "rate_per_lower_hz": g_lo,
            "rate_per_upper_hz": g_hi,
            "rate_per_vdc_sense_rad_s_per_v": g_vs,
            "rate_per_vdc_drive_rad_s_per_v": g_vd,
            "flicker_process_variance_v2": (noise.bias_flicker_v**2 / FLICKER_FLOOR_PER_VARIANCE),
        },
    )


def cross_axis(
    setup: AxesSetup, rate_rad_s: float = DEFAULT_RATE_RAD_S
) -> dict[str, dict[str, float]]:
    """The three-axis unit's cross-axis error: each gyro's rate error per rad/s on the others.

    Gyro i, turning at ``rate_rad_s`` about its own axis, sees a body rate w_j on axis j as
    m_ij w_j more rate (``three_axis`` misalignment); carried through its own closed form and
    inversion (central difference over w_j = +/-1 rad/s) that is m_ij times its scale factor.
    ``worst`` is the error per rad/s of rate perpendicular to the gyro, in the worst
    direction: hypot of the two.

    Returns:
        axis -> {other axis: rad/s per rad/s, ..., "worst": rad/s per rad/s}.
    """
    from ..interfaces import AXES

    out: dict[str, dict[str, float]] = {}
    for i, (a, op) in enumerate(zip(AXES, setup.ops, strict=True)):
        lin = _Linear(op, rate_rad_s)
        row: dict[str, float] = {}
        for j, b in enumerate(AXES):
            if j == i:
                continue
            m = setup.misalignment[i][j]
            h = _CROSS_STEP_RAD_S
            up = lin.estimate(rate=rate_rad_s + m * h)
            down = lin.estimate(rate=rate_rad_s - m * h)
            row[b] = (up - down) / (2.0 * h)
        row["worst"] = math.hypot(*row.values())
        out[a] = row
    return out


def _acceleration_terms(
    op: OperatingPoint, rate_rad_s: float, g_kp: float, g_kq: float, matched_hz_per_rad_s: float
) -> dict[str, dict[str, Any]]:
    """The budget's acceleration entries (see the module docstring), per device axis."""
    der = acceleration_derivatives(op)
    g = STANDARD_GRAVITY_M_S2
    c = op.coefficients
    rest = frequency_pair_scalar(c, op.time_ref_s, 0.0, c.k_p, c.k_q)
    first: dict[str, float | None] = {}
    second: dict[str, float | None] = {}
    dead: dict[str, float | None] = {}
    at_1g: dict[str, list[float] | None] = {}
    for j, axis in enumerate(DEVICE_AXES):
        first[axis] = g_kp * der.dk_p[j] + g_kq * der.dk_q[j]
        f = [0.0, 0.0, 0.0]
        try:
            f[j] = g
            up = rate_error_rad_s(op, f, rate_rad_s)
            f[j] = -g
            down = rate_error_rad_s(op, f, rate_rad_s)
            second[axis] = (up + down) / (2.0 * g * g)
            at_1g[axis] = [up, down]
        except ParameterError:
            second[axis] = None
            at_1g[axis] = None
        moved = frequency_pair_scalar(
            c, op.time_ref_s, 0.0, c.k_p + der.dk_p[j], c.k_q + der.dk_q[j]
        )
        if rest is None or moved is None:
            dead[axis] = None
        else:
            dead[axis] = abs((moved[1] - moved[0]) - (rest[1] - rest[0])) / matched_hz_per_rad_s
    return {
        ACCELERATION_KEYS[0]: first,
        ACCELERATION_KEYS[1]: second,
        ACCELERATION_KEYS[2]: dead,
        ACCELERATION_KEYS[3]: at_1g,
    }
