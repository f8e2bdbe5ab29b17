"""Bandwidth of the loop readout against the measurement model's first-order tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cberb_ros.model import mode_matched_point
from cberb_ros.model.transient import LoopSettings, RateProfile, readout_response, simulate

B_HZ = 50.0
LOOPS = LoopSettings(amplitude_sense_m=2e-10, amplitude_drive_m=2e-10, tracker_bandwidth_hz=B_HZ)
QS = (1e3, 1e4, 1e5)


def _phasor(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    """Complex amplitude of the f component of y(t) by least squares (with an offset)."""
    a = np.column_stack([np.ones_like(t), np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    c = np.linalg.lstsq(a, y, rcond=None)[0]
    return complex(c[1], -c[2])


@pytest.mark.parametrize("q", QS)
def test_swept_sine_response_is_the_first_order_tracker(q: float) -> None:
    op = mode_matched_point(vdc_sense=5.0, quality_factor=q)
    for f in (5.0, 20.0, 50.0):
        period = 1.0 / f
        res = simulate(
            op, RateProfile("sine", 100.0, 10.0, period_s=period), 0.05 + 3 * period,
            loops=LOOPS, steps_per_period=100, output_rate_hz=4000.0,
        )  # fmt: skip
        sel = res.time_s >= res.time_s[-1] - 2 * period
        t = res.time_s[sel]
        h = _phasor(t, res.rate_estimate_rad_s[sel], f) / _phasor(t, res.rate_applied_rad_s[sel], f)
        first_order = 1.0 / (1.0 + 1j * f / B_HZ)
        assert abs(h) / abs(first_order) == pytest.approx(1.0, abs=0.10)
        assert abs(math.degrees(np.angle(h / first_order))) < 5.0
        # The loop's own response (PLL behind the demodulator's low-pass) is closer still.
        closed = complex(readout_response(f, B_HZ, LOOPS.lpf_factor))
        assert abs(h) / abs(closed) == pytest.approx(1.0, abs=0.02)
        assert abs(math.degrees(np.angle(h / closed))) < 1.0


@pytest.mark.parametrize("q", QS)
def test_rate_step_follows_the_tracker_not_the_mechanical_bandwidth(q: float) -> None:
    op = mode_matched_point(vdc_sense=5.0, quality_factor=q)
    t0, rise, step = 0.01, 1e-4, 10.0
    res = simulate(
        op, RateProfile("step", 100.0, step, t0_s=t0, rise_s=rise), 0.08, loops=LOOPS,
        steps_per_period=100, output_rate_hz=4000.0,
    )  # fmt: skip
    t = res.time_s
    lag = np.clip(t - t0 - rise / 2, 0.0, None)
    model = 100.0 + step * (1.0 - np.exp(-2 * np.pi * B_HZ * lag)) * (t > t0 + rise / 2)
    err = np.abs(res.rate_estimate_rad_s - model) / step
    assert err.max() < 0.10
    # Settled within 10 tracker time constants, however slow the mechanics (2Q / omega);
    # averaged over one beat of the two modes (the damping ripple at the split frequency).
    beat_s = 1.0 / float(res.quasi_static_upper_hz[-1] - res.quasi_static_lower_hz[-1])
    late = t > max(t0 + 10 / (2 * np.pi * B_HZ), t[-1] - beat_s)
    assert res.rate_estimate_rad_s[late].mean() == pytest.approx(100.0 + step, rel=1e-3)
