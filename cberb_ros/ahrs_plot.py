"""The PNG of ``cberb ahrs``: the truth's attitude, and each chain's heading and tilt error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .robot.comparison import Comparison

__all__ = ["plot_comparison"]

_COLOURS = {"cberb": "C0", "gaussian": "C3", "ideal": "0.5"}


def _euler_deg(q: np.ndarray) -> np.ndarray:
    """ZYX angles (roll, pitch, yaw) of [w, x, y, z] attitudes, degrees."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack((roll, pitch, yaw), axis=1))


def plot_comparison(comparison: Comparison, path: str | Path, *, title: str = "") -> Path:
    """Three panels against time: truth roll/pitch/yaw, heading error, tilt error (degrees)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj = comparison.trajectory
    t = np.linspace(0.0, traj.duration_s, 2000)
    euler = _euler_deg(traj.at(t).orientation)
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    start = 0.0
    for seg in traj.segments:
        if seg.axis:
            for ax in axes:
                ax.axvspan(start, start + seg.duration_s, color="0.92", lw=0)
            axes[0].text(
                start + seg.duration_s / 2,
                1.02,
                seg.label,
                fontsize=6,
                ha="center",
                va="bottom",
                rotation=20,
                transform=axes[0].get_xaxis_transform(),
            )
        start += seg.duration_s
    for k, name in enumerate(("roll", "pitch", "yaw")):
        axes[0].plot(t, euler[:, k], f"C{k + 4}", lw=1.2, label=name)
    axes[0].set_ylabel("truth, deg")
    axes[0].legend(fontsize=7, loc="lower left")
    for name, res in comparison.results.items():
        colour = _COLOURS.get(name)
        e = res.errors
        s = res.summary
        axes[1].plot(
            e.time_s,
            np.degrees(e.heading_rad),
            color=colour,
            lw=1,
            label=f"{res.label}: final {math.degrees(s.heading_final_rad):+.3g} deg",
        )
        axes[2].semilogy(
            e.time_s,
            np.maximum(np.degrees(e.tilt_rad), 1e-5),
            color=colour,
            lw=0.8,
            label=f"{res.label}: rms {math.degrees(s.tilt_rms_rad):.2g} deg",
        )
        drift = res.predicted.get("heading_bias_final_rad")
        if drift is not None:
            axes[1].plot(
                [e.time_s[-1]],
                [math.degrees(drift)],
                marker="x",
                color=colour,
                ls="",
                label="predicted by its turn-on bias",
            )
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("heading error, deg")
    axes[1].legend(fontsize=7)
    axes[2].set_ylabel("tilt error, deg")
    axes[2].set_xlabel("time since the motion started, s")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or "Fusion AHRS fed by each gyro (truth accelerometer)", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
