"""PNG of an Allan deviation with its IEEE Std 952 fit (and a predicted budget, if given)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cberb_ros.bags.replay_plot import save_figure
from cberb_ros.sensor.allan import BIAS_INSTABILITY_FACTOR, AllanCurve, NoiseFit

Prediction = Mapping[str, float | None]
"""``arw_rad_s_per_sqrt_hz``, ``bias_instability_rad_s``, ``rate_random_walk_rad_s_per_sqrt_s``."""


def _lines(
    tau: np.ndarray, n: float | None, b: float | None, k: float | None
) -> list[tuple[str, np.ndarray]]:
    """The three IEEE 952 asymptotes over ``tau``: N/sqrt(tau), 0.664 B, K sqrt(tau/3)."""
    out = []
    if n is not None:
        out.append((f"N = {n:.3g} rad/s/sqrt(Hz) (slope -1/2)", n / np.sqrt(tau)))
    if b is not None:
        out.append(
            (f"B = {b:.3g} rad/s (floor 0.664 B)", np.full(tau.size, BIAS_INSTABILITY_FACTOR * b))
        )
    if k is not None:
        out.append((f"K = {k:.3g} rad/s/sqrt(s) (slope +1/2)", k * np.sqrt(tau / 3.0)))
    return out


def plot_allan(
    curve: AllanCurve,
    fit: NoiseFit,
    out: str | Path,
    *,
    prediction: Prediction | None = None,
    title: str = "",
) -> Path:
    """Write the Allan deviation, the fitted slopes and (dashed) a prediction's, as PNG.

    Points the fit does not use (too few independent clusters) are drawn hollow.

    Raises:
        BagError: The file cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    ok = curve.reliable
    ax.loglog(curve.tau_s[ok], curve.adev[ok], "o", color="C0", ms=4, label="Allan deviation")
    if (~ok).any():
        ax.loglog(
            curve.tau_s[~ok],
            curve.adev[~ok],
            "o",
            mfc="none",
            color="C0",
            ms=4,
            label="too few clusters (not fitted)",
        )
    span = np.geomspace(curve.tau_s.min(), curve.tau_s.max(), 200)
    for i, (label, values) in enumerate(
        _lines(
            span,
            fit.arw_rad_s_per_sqrt_hz,
            fit.bias_instability_rad_s,
            fit.rate_random_walk_rad_s_per_sqrt_s,
        )
    ):
        ax.loglog(span, values, "-", color=f"C{i + 1}", lw=1.0, label=f"fit: {label}")
    if prediction:
        for i, (label, values) in enumerate(
            _lines(
                span,
                prediction.get("arw_rad_s_per_sqrt_hz"),
                prediction.get("bias_instability_rad_s"),
                prediction.get("rate_random_walk_rad_s_per_sqrt_s"),
            )
        ):
            ax.loglog(span, values, "--", color=f"C{i + 4}", lw=1.0, label=f"budget: {label}")
    if fit.arw_rad_s_per_sqrt_hz is not None and span[0] <= 1.0 <= span[-1]:
        ax.plot([1.0], [fit.arw_rad_s_per_sqrt_hz], "k+", ms=10)
    if fit.rate_random_walk_rad_s_per_sqrt_s is not None and span[0] <= 3.0 <= span[-1]:
        ax.plot([3.0], [fit.rate_random_walk_rad_s_per_sqrt_s], "kx", ms=8)
    grade = fit.grade or "n/a"
    extra = f"{title}: " if title else ""
    ax.set_title(f"{extra}IEEE Std 952 fit, grade {grade}")
    ax.set_xlabel("averaging time tau (s)")
    ax.set_ylabel("Allan deviation (rad/s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    lo, hi = float(curve.adev.min()), float(curve.adev.max())
    if math.isfinite(lo) and lo > 0:
        ax.set_ylim(lo / 3, hi * 3)
    return save_figure(fig, out)


__all__ = ["Prediction", "plot_allan"]
