"""PNG of a ``cberb transient`` run: frequencies and rate against the quasi-static model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .model.transient import TransientResult

__all__ = ["plot_transient"]


def plot_transient(res: TransientResult, path: str | Path, *, tracker_bandwidth_hz: float) -> Path:
    """Rate estimate, applied rate and the first-order tracker's response to it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import lfilter

    t = res.time_s
    dt = float(np.median(np.diff(t)))
    # The measurement model: the applied rate through a first-order tracker of bandwidth B.
    pole = np.exp(-2 * np.pi * tracker_bandwidth_hz * dt)
    tracker = lfilter([1 - pole], [1, -pole], res.rate_applied_rad_s,
                      zi=[pole * res.rate_applied_rad_s[0]])[0]  # fmt: skip
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    axes[0].plot(t * 1e3, res.rate_applied_rad_s, "k:", label="applied")
    axes[0].plot(
        t * 1e3, tracker, "C1--", label=f"first-order tracker, B = {tracker_bandwidth_hz:g} Hz"
    )
    axes[0].plot(t * 1e3, res.rate_estimate_rad_s, "C0", lw=1, label="loops in time")
    axes[0].set_ylabel("rate, rad/s")
    axes[0].legend(fontsize=8)
    split = res.upper_hz - res.lower_hz
    axes[1].plot(t * 1e3, split, "C0", lw=1, label="loops")
    axes[1].plot(t * 1e3, res.quasi_static_upper_hz - res.quasi_static_lower_hz, "k:",
                 label="quasi-static eigenfrequencies")  # fmt: skip
    axes[1].set_ylabel("split, Hz")
    axes[1].set_xlabel("time, ms")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
