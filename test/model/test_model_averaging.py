"""Amplitude-frequency effect: averaging prediction against the loops in time."""

from __future__ import annotations

import numpy as np
import pytest

from cberb_ros.model import OperatingPoint, mode_matched_point
from cberb_ros.model.averaging import (
    amplitude_frequency_coefficient_hz_per_m2,
    amplitude_frequency_shift_hz,
    amplitude_frequency_shift_hz_per_m,
    amplitude_rate_error_rad_s,
)
from cberb_ros.model.inversion import rate_noise_gain_rad_s_per_hz
from cberb_ros.model.transient import LoopSettings, RateProfile, simulate

OP = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=1e4)


def _loop_frequencies(amplitude_m: float) -> tuple[float, float]:
    loops = LoopSettings(amplitude_sense_m=amplitude_m, amplitude_drive_m=amplitude_m)
    res = simulate(
        OP, RateProfile("constant", 0.0), 0.15, loops=loops, steps_per_period=100,
        output_rate_hz=2000.0,
    )  # fmt: skip
    sel = res.time_s > 0.05
    return float(res.lower_hz[sel].mean()), float(res.upper_hz[sel].mean())


def test_amplitude_shift_in_time_matches_averaging() -> None:
    base = _loop_frequencies(2e-10)
    errors = {}
    for amplitude in (0.1e-6, 0.2e-6):
        lo, hi = _loop_frequencies(amplitude)
        for direction, measured in (("sense", lo - base[0]), ("drive", hi - base[1])):
            predicted = amplitude_frequency_shift_hz(OP, direction, amplitude)
            assert predicted < 0  # softening
            assert measured == pytest.approx(predicted, rel=0.05)
            errors[(direction, amplitude)] = measured / predicted - 1.0
    # What is left is the next order, A^4: doubling the amplitude quadruples it.
    for direction in ("sense", "drive"):
        ratio = errors[(direction, 0.2e-6)] / errors[(direction, 0.1e-6)]
        assert 3.0 < ratio < 5.0


def test_shift_per_amplitude_and_rate_error() -> None:
    kappa = amplitude_frequency_coefficient_hz_per_m2(OP, "sense")
    a = 0.2e-6
    h = 1e-10
    fd = (
        amplitude_frequency_shift_hz(OP, "sense", a + h)
        - amplitude_frequency_shift_hz(OP, "sense", a - h)
    ) / (2 * h)
    assert amplitude_frequency_shift_hz_per_m(OP, "sense", a) == pytest.approx(fd, rel=1e-6)
    assert amplitude_frequency_shift_hz_per_m(OP, "sense", a) == pytest.approx(2 * kappa * a)
    # The shift grows as V^2 / h^5: an unbiased direction has none.
    assert amplitude_frequency_coefficient_hz_per_m2(OperatingPoint(), "drive") == 0.0
    mm = mode_matched_point(vdc_sense=5.0)
    err = amplitude_rate_error_rad_s(mm, 10.0, "drive", a, 1e-9)
    expected = abs(amplitude_frequency_shift_hz_per_m(mm, "drive", a)) * 1e-9
    assert err == pytest.approx(expected * float(rate_noise_gain_rad_s_per_hz(mm, 10.0)))
    assert np.isfinite(err) and err > 0
