"""Diagnostics content of the sensor, free of ROS: a level, a message and key/value pairs.

The node only converts a ``Diagnosis`` into ``diagnostic_msgs/DiagnosticStatus``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np

from ..interfaces import AXES
from ..model.errors import CberbError
from ..model.gyroscopic import coupled_frequencies, split_slope_hz_per_rad_s
from ..model.reduced import OperatingPoint
from ..model.thermal import ThermalProperties
from .budget import ACCELERATION_KEYS, budget, cross_axis
from .estimation import RateEstimator
from .noise import NoiseSettings
from .operating import NEAR_INSTABILITY_FRACTION, instability_onset_rad_s, max_rate_rad_s
from .settings import setting
from .temperature import TemperatureSettings
from .three_axis import AxesSetup

__all__ = [
    "MATCHED_RATE_RAD_S",
    "PULL_IN_WARN_MARGIN",
    "QUADRATIC_RATIO",
    "REGIMES",
    "DiagnosticLevel",
    "Diagnosis",
    "OperatingPointSummary",
    "AXIS_KEYS",
    "diagnose",
    "diagnose_axes",
    "error_budget_values",
    "gyro_sim_values",
    "summarize",
]

REGIMES = ("matched", "mismatched-linear", "mismatched-quadratic", "near instability")
# Matched: the zero-rate split is below the Coriolis split of this rate.
MATCHED_RATE_RAD_S = 0.01
# Below this fraction of the matched (Coriolis) sensitivity the split is quadratic.
QUADRATIC_RATIO = 0.5
# A bias this close to pull-in (1 - V / V_pull-in) is a warning.
PULL_IN_WARN_MARGIN = 0.05


class DiagnosticLevel(IntEnum):
    """Same numbers as diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class OperatingPointSummary:
    """What diagnostics need of one operating point, computed once."""

    vdc_drive: float
    vdc_sense: float
    zero_rate_lower_hz: float
    zero_rate_upper_hz: float
    zero_rate_split_hz: float
    matched_sensitivity_hz_per_rad_s: float  # G / (2 pi sqrt(m_p m_q)): the Coriolis slope
    instability_onset_rad_s: float
    max_rate_rad_s: float
    pull_in_drive_v: float
    pull_in_sense_v: float
    pull_in_margin_drive: float
    pull_in_margin_sense: float
    quality_factor: float

    @property
    def is_matched(self) -> bool:
        return self.zero_rate_split_hz <= self.matched_sensitivity_hz_per_rad_s * MATCHED_RATE_RAD_S


@lru_cache(maxsize=32)
def summarize(op: OperatingPoint) -> OperatingPointSummary:
    """Rest frequencies, slopes and limits of an operating point."""
    c = op.coefficients
    zero = coupled_frequencies(op, 0.0)
    return OperatingPointSummary(
        vdc_drive=op.vdc_drive,
        vdc_sense=op.vdc_sense,
        zero_rate_lower_hz=float(zero.lower_hz),
        zero_rate_upper_hz=float(zero.upper_hz),
        zero_rate_split_hz=float(zero.split_hz),
        matched_sensitivity_hz_per_rad_s=abs(c.g) / (2.0 * math.pi * math.sqrt(c.m_p * c.m_q)),
        instability_onset_rad_s=instability_onset_rad_s(op),
        max_rate_rad_s=max_rate_rad_s(op),
        pull_in_drive_v=op.drive.pull_in_v,
        pull_in_sense_v=op.sense.pull_in_v,
        pull_in_margin_drive=op.drive.pull_in_margin,
        pull_in_margin_sense=op.sense.pull_in_margin,
        quality_factor=op.quality_factor,
    )


@dataclass(frozen=True)
class Diagnosis:
    """Level, one-line message and ordered key/value pairs (values already strings)."""

    level: DiagnosticLevel
    message: str
    regime: str
    values: tuple[tuple[str, str], ...]

    def as_dict(self) -> dict[str, str]:
        return dict(self.values)


def _fmt(value: float) -> str:
    return f"{value:.9g}"


def _key(name: str) -> str:
    """The diagnostics key of a setting (the schema names it once)."""
    return setting(name).diag_key


def _flag(value: bool) -> str:
    return str(bool(value)).lower()


@lru_cache(maxsize=32)
def error_budget_values(
    op: OperatingPoint,
    noise: NoiseSettings,
    thermal: ThermalProperties,
    temperature: TemperatureSettings,
) -> tuple[tuple[str, str], ...]:
    """Diagnostics keys of the noise budget at this configuration (at 10 rad/s).

    The predicted ARW and bias instability, each source's share of the Allan variance at
    1 s (``share_<source>``), the dominant source, the grade, the temperature coefficients
    and the acceleration sensitivities per device axis (``g_sensitivity_<axis>_rad_s_per_m_s2``,
    ``g2_sensitivity_<axis>_rad_s_per_m2_s4``, ``g_dead_band_<axis>_rad_s_per_m_s2``, axis
    axial, sense or drive; "nan" where undefined); empty where the budget does not hold (a
    rate too close to instability).
    """
    try:
        b = budget(op, noise, thermal=thermal, temperature=temperature)
    except (CberbError, ArithmeticError):
        return ()
    out = [
        ("arw_rad_s_per_sqrt_hz", _fmt(b.arw_rad_s_per_sqrt_hz)),
        ("bias_instability_rad_s", _fmt(b.bias_instability_rad_s)),
        ("rate_random_walk_rad_s_per_sqrt_s", _fmt(b.rate_random_walk_rad_s_per_sqrt_s)),
        ("dominant_source", b.dominant),
        ("grade", b.grade),
        *((f"share_{k}", _fmt(v)) for k, v in b.shares().items()),
        (
            "rate_error_temperature_coefficient_rad_s_per_k",
            _fmt(b.rate_error_temperature_coefficient_rad_s_per_k),
        ),
        (
            "scale_factor_temperature_coefficient_ppm_per_k",
            _fmt(b.scale_factor_temperature_coefficient_ppm_per_k),
        ),
        ("dead_band_rad_s_per_k", _fmt(b.dead_band_rad_s_per_k)),
        ("budget_rate_rad_s", _fmt(b.rate_rad_s)),
    ]
    # Acceleration, per device axis: g_sensitivity_axial_rad_s_per_m_s2 and so on.
    for key in ACCELERATION_KEYS[:3]:
        head, unit = key.split("_rad_s_per_", 1)
        for axis, value in b.acceleration[key].items():
            out.append((f"{head}_{axis}_rad_s_per_{unit}", "nan" if value is None else _fmt(value)))
    return tuple(out)


def gyro_sim_values(
    *,
    rate_source: str,
    command_rad_s: float,
    estimate_rad_s: float | None,
    sensitive_axis: str,
    frame_id: str,
    publish_rate_hz: float,
    published: int,
    dropped_total: int,
    invalid_total: int,
    clamped_total: int,
    resyncs: int,
    temperature_k: float | None = None,
    rate_input: str = "command",
    truth_timeout_s: float = 0.5,
    truth_received: int = 0,
    truth_age_s: float | None = None,
    dropped_truth_total: int = 0,
) -> list[tuple[str, str]]:
    """gyro_sim's own diagnostics keys beyond ``diagnose``'s, for the node and ``simulate``.

    ``truth_age_s``: node-clock time since the last truth message (None: none yet, or a
    command input).
    """
    return [
        ("rate_source", rate_source),
        ("command_rad_s", _fmt(command_rad_s)),
        ("rate_estimate_rad_s", "nan" if estimate_rad_s is None else _fmt(estimate_rad_s)),
        (_key("sensitive_axis"), sensitive_axis),
        (_key("frame_id"), frame_id),
        (_key("publish_rate"), _fmt(publish_rate_hz)),
        ("samples_published", str(int(published))),
        ("dropped_commands_total", str(int(dropped_total))),
        ("invalid_estimates_total", str(int(invalid_total))),
        ("clamped_samples_total", str(int(clamped_total))),
        ("sample_clock_resyncs", str(int(resyncs))),
        ("sensed_temperature_k", "nan" if temperature_k is None else _fmt(temperature_k)),
        (_key("input"), rate_input),
        (_key("truth_timeout_s"), _fmt(truth_timeout_s)),
        ("truth_messages", str(int(truth_received))),
        ("truth_age_s", "nan" if truth_age_s is None else _fmt(truth_age_s)),
        ("dropped_truth_total", str(int(dropped_truth_total))),
    ]


def diagnose(
    op: OperatingPoint,
    rate_rad_s: float,
    *,
    noise: NoiseSettings,
    mode_match: bool = False,
    clamped: bool = False,
    dropped_commands: int = 0,
    invalid_estimates: int = 0,
    warnings: Iterable[str] = (),
    extra: Iterable[tuple[str, str]] = (),
) -> Diagnosis:
    """Diagnose the sensor at this operating point and (applied) rate.

    Regimes: ``matched`` (the zero-rate split is below the Coriolis split of 0.01 rad/s: the
    split is linear in |rate|); ``mismatched-linear`` (mismatched, but at this rate the
    Coriolis split dominates: sensitivity at least half the matched one); ``mismatched-
    quadratic`` (sensitivity below half the matched one: the split grows with rate^2, WARN);
    ``near instability`` (|rate| at least 80 % of the instability onset, WARN). A clamped
    command is an ERROR; dropped commands, invalid estimates, a pull-in margin below 5 % and
    each of ``warnings`` (a note of the caller's, e.g. a silent truth input) are warnings.
    """
    s = summarize(op)
    rate = float(rate_rad_s)
    sweep = coupled_frequencies(op, rate)
    sens = float(np.abs(split_slope_hz_per_rad_s(op, rate)))
    ratio = sens / s.matched_sensitivity_hz_per_rad_s
    var = float(RateEstimator(op, noise).rate_variance(rate)[0]) if noise.enabled else 0.0
    level = DiagnosticLevel.OK
    notes: list[str] = []

    if abs(rate) >= NEAR_INSTABILITY_FRACTION * s.instability_onset_rad_s:
        regime = "near instability"
        level = DiagnosticLevel.WARN
        notes.append(
            f"|rate| {abs(rate):.6g} rad/s is {abs(rate) / s.instability_onset_rad_s:.1%} of the "
            f"instability onset {s.instability_onset_rad_s:.6g} rad/s"
        )
    elif s.is_matched:
        regime = "matched"
    elif ratio < QUADRATIC_RATIO:
        regime = "mismatched-quadratic"
        level = DiagnosticLevel.WARN
        notes.append(
            f"sensitivity {sens:.3g} Hz per rad/s is {ratio:.2%} of the matched "
            f"{s.matched_sensitivity_hz_per_rad_s:.4g}; "
            f"zero-rate split {s.zero_rate_split_hz:.4g} Hz"
        )
    else:
        regime = "mismatched-linear"
    if clamped:
        level = DiagnosticLevel.ERROR
        notes.insert(0, f"command clamped to +/-{s.max_rate_rad_s:.6g} rad/s (stable range)")
    margin = min(s.pull_in_margin_drive, s.pull_in_margin_sense)
    if margin < PULL_IN_WARN_MARGIN:
        level = max(level, DiagnosticLevel.WARN)
        notes.append(f"bias within {margin:.2%} of pull-in")
    if dropped_commands:
        level = max(level, DiagnosticLevel.WARN)
        notes.append(f"{dropped_commands} non-finite input message(s) dropped")
    if invalid_estimates:
        level = max(level, DiagnosticLevel.WARN)
        notes.append(f"{invalid_estimates} frequency pair(s) no rate produces")
    for note in warnings:
        level = max(level, DiagnosticLevel.WARN)
        notes.append(note)
    message = regime if not notes else f"{regime}: " + "; ".join(notes)

    values: list[tuple[str, str]] = [
        ("regime", regime),
        ("rate_rad_s", _fmt(rate)),
        (_key("vdc_drive"), _fmt(op.vdc_drive)),
        (_key("vdc_sense"), _fmt(op.vdc_sense)),
        (_key("mode_match"), _flag(mode_match)),
        ("lower_hz", _fmt(float(sweep.lower_hz))),
        ("upper_hz", _fmt(float(sweep.upper_hz))),
        ("split_hz", _fmt(float(sweep.split_hz))),
        ("zero_rate_split_hz", _fmt(s.zero_rate_split_hz)),
        ("sensitivity_hz_per_rad_s", _fmt(sens)),
        ("matched_sensitivity_hz_per_rad_s", _fmt(s.matched_sensitivity_hz_per_rad_s)),
        ("sensitivity_ratio", _fmt(ratio)),
        ("rate_stddev_rad_s", _fmt(math.sqrt(var))),
        ("pull_in_drive_v", _fmt(s.pull_in_drive_v)),
        ("pull_in_sense_v", _fmt(s.pull_in_sense_v)),
        ("pull_in_margin_drive", _fmt(s.pull_in_margin_drive)),
        ("pull_in_margin_sense", _fmt(s.pull_in_margin_sense)),
        ("instability_onset_rad_s", _fmt(s.instability_onset_rad_s)),
        ("max_rate_rad_s", _fmt(s.max_rate_rad_s)),
        (_key("quality_factor"), _fmt(s.quality_factor)),
        (_key("noise"), _flag(noise.enabled)),
        ("frequency_stddev_hz", _fmt(noise.frequency_std_hz)),
        ("clamped", str(bool(clamped)).lower()),
        ("dropped_commands", str(int(dropped_commands))),
        ("invalid_estimates", str(int(invalid_estimates))),
    ]
    values.extend((str(k), str(v)) for k, v in extra)
    return Diagnosis(DiagnosticLevel(level), message, regime, tuple(values))


@lru_cache(maxsize=8)
def _cross_axis(setup: AxesSetup) -> dict[str, dict[str, float]] | None:
    try:
        return cross_axis(setup)
    except (CberbError, ArithmeticError):
        return None


# The keys each gyro of the three-axis unit reports under its prefix (``x.vdc_drive_v``).
AXIS_KEYS = (
    "regime",
    "rate_rad_s",
    "vdc_drive_v",
    "vdc_sense_v",
    "zero_rate_split_hz",
    "sensitivity_hz_per_rad_s",
    "matched_sensitivity_hz_per_rad_s",
    "rate_stddev_rad_s",
    "pull_in_drive_v",
    "pull_in_sense_v",
    "pull_in_margin_drive",
    "pull_in_margin_sense",
    "max_rate_rad_s",
    "clamped",
    "invalid_estimates",
)


def diagnose_axes(
    per_axis: Sequence[Diagnosis],
    setup: AxesSetup,
    *,
    estimates_rad_s: Sequence[float] | None = None,
    misalignment: bool = True,
    extra: Iterable[tuple[str, str]] = (),
) -> Diagnosis:
    """One status for the three-axis unit from each gyro's ``diagnose``.

    The level is the worst axis'; the message names each axis whose gyro has something to
    say. The unprefixed keys are the x gyro's (a one-axis reader sees a complete status),
    with ``device_spread`` and ``seed`` (what drew the unit);
    each gyro adds ``AXIS_KEYS`` under its prefix (``y.vdc_drive_v``: its own matched drive
    bias), its misalignment angles (``y.misalignment_rad``: toward x, toward z; not where
    ``misalignment`` is False, as for rate_estimator, which does not know them), its last
    estimate, its worst cross-axis error (``y.cross_axis_rad_s_per_rad_s``, rad/s per rad/s
    of rate perpendicular to it, ``budget.cross_axis``) and, from its device,
    ``y.beam_width_m`` and ``y.beam_thickness_m`` (the two dimensions that set the sense
    and drive stiffness).
    """

    level = max(d.level for d in per_axis)
    noted = [
        f"{a}: {d.message}" for a, d in zip(AXES, per_axis, strict=True) if d.message != d.regime
    ]
    regimes = {d.regime for d in per_axis}
    head = per_axis[0].regime if len(regimes) == 1 else "/".join(d.regime for d in per_axis)
    message = head if not noted else f"{head}: " + "; ".join(noted)
    values: list[tuple[str, str]] = list(per_axis[0].values)
    # What drew the unit: with them a reader of the diagnostics rebuilds every gyro.
    values.append((_key("device_spread"), _fmt(setup.device_spread)))
    values.append((_key("seed"), str(setup.seed)))
    cross = _cross_axis(setup) if misalignment else None
    for i, (a, d) in enumerate(zip(AXES, per_axis, strict=True)):
        own = d.as_dict()
        values.extend((f"{a}.{k}", own[k]) for k in AXIS_KEYS if k in own)
        if misalignment:
            angles = setup.angles_rad(i)
            values.append((f"{a}.misalignment_rad", ",".join(_fmt(v) for v in angles)))
            if cross is not None:
                values.append((f"{a}.cross_axis_rad_s_per_rad_s", _fmt(cross[a]["worst"])))
        if estimates_rad_s is not None:
            values.append((f"{a}.rate_estimate_rad_s", _fmt(estimates_rad_s[i])))
        dev = setup.devices[i]
        values.append((f"{a}.beam_width_m", _fmt(dev.beam_width)))
        values.append((f"{a}.beam_thickness_m", _fmt(dev.beam_thickness)))
    values.extend((str(k), str(v)) for k, v in extra)
    return Diagnosis(DiagnosticLevel(level), message, per_axis[0].regime, tuple(values))
