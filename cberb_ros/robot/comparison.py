"""The robot-stack comparison, ROS-free: each chain's attitude errors against the truth.

A chain is a gyro feeding the attitude filter; the run records the truth's attitude and each
chain's ``imu/data`` (stamps and quaternions). ``compare`` puts each estimate against the
truth at its stamp (slerp between truth samples), sums the errors up and sets them beside
what the gyro's noise predicts for this filter:

* white noise of angle random walk N: the heading is a random walk, 1 sigma ``N sqrt(T)``
  after T s; the tilt, held by the accelerometer feedback of gain K (1/s), is a first-order
  loop per horizontal axis, RMS ``N / sqrt(2 K)`` each, ``N / sqrt(K)`` for the tilt angle;
* a bias b (rad/s, body frame): the heading drifts by the integral of its world-vertical
  part, ``int (q b q*)_z dt``, and the tilt settles at ``|b_horizontal| / K``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..interfaces import NS_PER_S
from .metrics import AttitudeErrors, ErrorSummary, attitude_errors, interpolate_attitude, summarise
from .quaternion import rotate
from .trajectory import Trajectory

__all__ = [
    "SERIES_POINTS",
    "ChainRecord",
    "ChainResult",
    "Comparison",
    "bias_heading_drift_rad",
    "compare",
    "white_noise_prediction",
]

Array = NDArray[np.float64]
SERIES_POINTS = 500  # the errors in time in the JSON: every k-th sample, at most this many


@dataclass
class ChainRecord:
    """What one chain's filter published: stamps (ns) and attitudes [w, x, y, z]."""

    name: str
    label: str
    stamp_ns: list[int] = field(default_factory=list)
    orientation: list[Array] = field(default_factory=list)
    gyro_stamp_ns: list[int] = field(default_factory=list)  # the gyro's imu/data_raw
    gyro_rate_rad_s: list[Array] = field(default_factory=list)
    arw_rad_s_per_sqrt_hz: float = math.nan
    bias_rad_s: Array | None = None  # a known constant bias (body frame), if any
    counts: dict[str, int] = field(default_factory=dict)
    gyro: dict[str, Any] = field(default_factory=dict)
    available: bool = True
    reason: str = ""


@dataclass(frozen=True)
class ChainResult:
    """One chain's errors in time, their summary and the noise's predictions."""

    name: str
    label: str
    errors: AttitudeErrors
    summary: ErrorSummary
    predicted: dict[str, float]
    record: ChainRecord
    bias_heading_rad: Array | None = None  # the known bias's heading drift at each sample
    gyro_error: dict[str, list[float]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        e = self.errors
        every = max(1, -(-e.time_s.size // SERIES_POINTS))
        return {
            "label": self.label,
            "available": True,
            "summary": self.summary.as_dict(),
            "series": {
                "time_s": e.time_s[::every].tolist(),
                "heading_rad": e.heading_rad[::every].tolist(),
                "tilt_rad": e.tilt_rad[::every].tolist(),
                "attitude_rad": e.attitude_rad[::every].tolist(),
            },
            "predicted": dict(self.predicted),
            "counts": dict(self.record.counts),
            "gyro": dict(self.record.gyro),
            "gyro_error": {k: list(v) for k, v in self.gyro_error.items()},
        }


@dataclass(frozen=True)
class Comparison:
    """Every chain's result (or why it did not run), with the run's truth."""

    trajectory: Trajectory
    rate_hz: float
    gain: float
    results: dict[str, ChainResult]
    missing: dict[str, ChainRecord]
    truth_time_s: Array  # the truth's samples as received, s since the motion started
    truth_orientation: Array

    def as_dict(self) -> dict[str, Any]:
        chains: dict[str, Any] = {n: r.as_dict() for n, r in self.results.items()}
        for n, rec in self.missing.items():
            chains[n] = {"label": rec.label, "available": False, "reason": rec.reason}
        starts = np.concatenate(
            ([0.0], np.cumsum([s.duration_s for s in self.trajectory.segments]))
        )
        return {
            "duration_s": self.trajectory.duration_s,
            "rate_hz": self.rate_hz,
            "filter": {"library": "imufusion (Fusion AHRS)", "gain": self.gain},
            "trajectory": [
                {
                    "label": s.label,
                    "start_s": float(starts[i]),
                    "duration_s": s.duration_s,
                    "axis": s.axis,
                    "angle_deg": math.degrees(s.angle_rad),
                }
                for i, s in enumerate(self.trajectory.segments)
            ],
            "chains": chains,
        }


def white_noise_prediction(
    arw_rad_s_per_sqrt_hz: float, duration_s: float, gain: float
) -> dict[str, float]:
    """What white rate noise alone gives this filter (module docstring)."""
    n = arw_rad_s_per_sqrt_hz
    tilt = n / math.sqrt(gain) if gain > 0.0 else math.inf
    return {
        "heading_white_1sigma_final_rad": n * math.sqrt(max(duration_s, 0.0)),
        "tilt_white_rms_rad": tilt,
    }


def bias_heading_drift_rad(time_s: ArrayLike, truth: ArrayLike, bias_rad_s: ArrayLike) -> Array:
    """The heading error a constant body-frame bias integrates to (trapezoid), rad."""
    t = np.asarray(time_s, dtype=float).reshape(-1)
    vertical = rotate(np.asarray(truth, dtype=float).reshape(-1, 4), np.asarray(bias_rad_s))[:, 2]
    steps = np.diff(t) * 0.5 * (vertical[1:] + vertical[:-1])
    return np.concatenate(([0.0], np.cumsum(steps)))


def _gyro_error(
    rec: ChainRecord, truth_t: Array, truth_rate: Array, start_ns: int, static_s: float
) -> dict[str, list[float]]:
    """What the filter was fed: the gyro's rate minus the truth's (linear in time), per axis.

    ``static_*`` covers the motion's first (static) stretch, where the error is the bias;
    the rest covers the whole record inside the truth's.
    """
    if not rec.gyro_stamp_ns:
        return {}
    t = (np.asarray(rec.gyro_stamp_ns, dtype=np.int64) - start_ns) / NS_PER_S
    inside = (t >= truth_t[0]) & (t <= truth_t[-1])
    if not np.any(inside):
        return {}
    t = t[inside]
    rate = np.asarray(rec.gyro_rate_rad_s, dtype=float).reshape(-1, 3)[inside]
    truth = np.stack([np.interp(t, truth_t, truth_rate[:, i]) for i in range(3)], axis=1)
    err = rate - truth
    out = {
        "mean_rad_s": err.mean(axis=0).tolist(),
        "std_rad_s": err.std(axis=0).tolist(),
    }
    static = (t >= 0.0) & (t <= static_s)
    if np.count_nonzero(static) >= 2:
        out["static_mean_rad_s"] = err[static].mean(axis=0).tolist()
    return out


def compare(
    trajectory: Trajectory,
    truth_stamp_ns: ArrayLike,
    truth_orientation: ArrayLike,
    records: list[ChainRecord],
    truth_rate_rad_s: ArrayLike | None = None,
    *,
    motion_start_ns: int,
    rate_hz: float,
    gain: float,
) -> Comparison:
    """Each chain against the truth; chains that published nothing go to ``missing``."""
    ts = np.asarray(truth_stamp_ns, dtype=np.int64)
    order = np.argsort(ts, kind="stable")
    ts = ts[order]
    keep = np.concatenate(([True], np.diff(ts) > 0))
    tq = np.asarray(truth_orientation, dtype=float).reshape(-1, 4)[order][keep]
    tw = (
        np.asarray(truth_rate_rad_s, dtype=float).reshape(-1, 3)[order][keep]
        if truth_rate_rad_s is not None
        else None
    )
    truth_t = (ts[keep] - motion_start_ns) / NS_PER_S
    results: dict[str, ChainResult] = {}
    missing: dict[str, ChainRecord] = {}
    for rec in records:
        if not rec.available:
            missing[rec.name] = rec
            continue
        est_t = (np.asarray(rec.stamp_ns, dtype=np.int64) - motion_start_ns) / NS_PER_S
        inside = (
            (est_t >= truth_t[0]) & (est_t <= truth_t[-1])
            if truth_t.size >= 2
            else np.zeros(est_t.size, dtype=bool)
        )
        if not np.any(inside):
            rec.available = False
            rec.reason = "its filter published nothing within the truth's record"
            missing[rec.name] = rec
            continue
        t = est_t[inside]
        q_est = np.asarray(rec.orientation, dtype=float).reshape(-1, 4)[inside]
        q_true = interpolate_attitude(t, truth_t, tq)
        errors = attitude_errors(t, q_est, q_true)
        summary = summarise(errors)
        predicted = white_noise_prediction(rec.arw_rad_s_per_sqrt_hz, summary.duration_s, gain)
        drift = None
        if rec.bias_rad_s is not None and np.any(np.asarray(rec.bias_rad_s) != 0.0):
            b = np.asarray(rec.bias_rad_s, dtype=float)
            drift = bias_heading_drift_rad(t - t[0], q_true, b)
            horizontal = math.hypot(float(b[0]), float(b[1]))  # level attitude
            predicted["heading_bias_final_rad"] = float(drift[-1])
            predicted["tilt_bias_level_rad"] = horizontal / gain if gain > 0 else math.inf
        gyro_error = (
            _gyro_error(rec, truth_t, tw, motion_start_ns, trajectory.segments[0].duration_s)
            if tw is not None
            else {}
        )
        results[rec.name] = ChainResult(
            rec.name, rec.label, errors, summary, predicted, rec, drift, gyro_error
        )
    return Comparison(trajectory, rate_hz, gain, results, missing, truth_t, tq)
