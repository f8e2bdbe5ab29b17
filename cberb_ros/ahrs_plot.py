"""The PNG of ``cberb ahrs``: the truth's attitude, and each chain's heading and tilt error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .robot.comparison import Comparison

__all__ = ["plot_comparison"]

_COLOURS = {"cberb": "C0", "cberb_no_g": "C2", "gaussian": "C3", "ideal": "0.55"}
_FLOOR_DEG = 1e-5  # log axes: errors below this (the ideal chain at rest) sit on it


def _euler_deg(q: np.ndarray) -> np.ndarray:
    """ZYX angles (roll, pitch, yaw) of [w, x, y, z] attitudes, degrees."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack((roll, pitch, yaw), axis=1))


def plot_comparison(comparison: Comparison, path: str | Path, *, title: str = "") -> Path:
    """Three panels against time: truth roll/pitch/yaw, |heading error|, tilt error (degrees).

    Dashed: what each gyro's noise predicts (the white noise's 1 sigma heading random walk
    N sqrt(t) and tilt N / sqrt(K); dotted: a known turn-on bias's heading drift).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj = comparison.trajectory
    t = np.linspace(0.0, traj.duration_s, 2000)
    euler = _euler_deg(traj.at(t).orientation)
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    start = 0.0
    shown = 0
    for seg in traj.segments:
        if seg.axis:
            for ax in axes:
                ax.axvspan(start, start + seg.duration_s, color="0.93", lw=0)
            axes[0].text(
                start + seg.duration_s / 2,
                0.97 - 0.08 * (shown % 2),
                seg.label,
                fontsize=7,
                ha="center",
                va="top",
                transform=axes[0].get_xaxis_transform(),
            )
            shown += 1
        start += seg.duration_s
    for k, name in enumerate(("roll", "pitch", "yaw")):
        axes[0].plot(t, euler[:, k], f"C{k + 4}", lw=1.2, label=name)
    axes[0].set_ylabel("truth, deg")
    axes[0].set_ylim(-130, 150)
    axes[0].legend(fontsize=7, loc="lower left")
    for name, res in comparison.results.items():
        colour = _COLOURS.get(name)
        e = res.errors
        s = res.summary
        heading = np.maximum(np.abs(np.degrees(e.heading_rad)), _FLOOR_DEG)
        axes[1].semilogy(
            e.time_s,
            heading,
            color=colour,
            lw=1,
            label=f"{res.label}: final {math.degrees(s.heading_final_rad):+.3g}",
        )
        tilt = np.maximum(np.degrees(e.tilt_rad), _FLOOR_DEG)
        axes[2].semilogy(
            e.time_s,
            tilt,
            color=colour,
            lw=0.8,
            label=f"{res.label}: rms {math.degrees(s.tilt_rms_rad):.2g}",
        )
        arw = res.record.arw_rad_s_per_sqrt_hz
        if arw > 0.0:
            elapsed = np.maximum(e.time_s - e.time_s[0], 0.0)
            axes[1].plot(
                e.time_s, np.degrees(arw * np.sqrt(elapsed)), color=colour, ls="--", lw=0.8
            )
            axes[2].axhline(
                math.degrees(res.predicted["tilt_white_rms_rad"]), color=colour, ls="--", lw=0.8
            )
        if res.bias_heading_rad is not None:
            axes[1].plot(
                e.time_s, np.abs(np.degrees(res.bias_heading_rad)), color=colour, ls=":", lw=1.2
            )
    axes[1].set_ylabel("|heading error|, deg")
    axes[1].legend(
        fontsize=7,
        loc="lower right",
        title="dashed: white noise 1 sigma; dotted: turn-on bias",
        title_fontsize=7,
    )
    axes[2].set_ylabel("tilt error, deg")
    axes[2].set_xlabel("time since the motion started, s")
    axes[2].legend(
        fontsize=7, loc="lower right", title="dashed: white noise N / sqrt(K)", title_fontsize=7
    )
    for ax in axes[1:]:
        ax.set_ylim(bottom=_FLOOR_DEG)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or "Fusion AHRS fed by each gyro and the truth's accelerometer", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
