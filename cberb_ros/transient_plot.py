"""PNGs of ``cberb transient``: a run against the quasi-static model, an amplitude sweep."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .model.transient import DEFAULT_AMPLITUDE_M, AmplitudeSweep, TransientResult

__all__ = ["plot_amplitude_sweep", "plot_transient"]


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
    return _finish(fig, axes[1], "split, Hz", "time, ms", path)


def plot_amplitude_sweep(sweep: AmplitudeSweep, path: str | Path, *, title: str) -> Path:
    """Both modes' rest frequency shift against amplitude, in time and from averaging."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a_um = sweep.amplitude_m * 1e6
    fine = np.linspace(0.0, float(a_um.max()), 200)
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for colour, name, measured, predicted in (
        ("C0", "sense", sweep.sense_shift_hz, sweep.sense_averaging_hz),
        ("C1", "drive", sweep.drive_shift_hz, sweep.drive_averaging_hz),
    ):
        # Averaging is exactly quadratic in the amplitude: draw it as the curve it is.
        kappa = float(predicted[-1] / a_um[-1] ** 2)
        axes[0].plot(fine, kappa * fine**2, colour, lw=1, label=f"{name}, first-order averaging")
        axes[0].plot(a_um, measured, colour + "o", ms=4, label=f"{name}, loops in time")
        axes[1].plot(a_um, 100 * (measured / predicted - 1.0), colour + "o-", ms=4, lw=1,
                     label=name)  # fmt: skip
    for ax in axes:
        ax.axvline(DEFAULT_AMPLITUDE_M * 1e6, color="0.6", ls=":", lw=1)
    axes[0].set_ylabel("rest frequency shift, Hz")
    axes[0].set_title(title, fontsize=9)
    axes[0].legend(fontsize=8)
    axes[1].axhline(0.0, color="k", lw=0.5)
    return _finish(
        fig, axes[1], "time / averaging - 1, % (next order: A^4)", "CoM carrier amplitude, um", path
    )


def _finish(fig: Any, bottom: Any, ylabel: str, xlabel: str, path: str | Path) -> Path:
    """Label and legend the bottom axes, write the figure as a PNG and close it."""
    import matplotlib.pyplot as plt

    bottom.set_ylabel(ylabel)
    bottom.set_xlabel(xlabel)
    bottom.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
