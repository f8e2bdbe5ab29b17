"""Amplitude-frequency effect: averaging prediction against the loops in time."""

from __future__ import annotations

import numpy as np
import pytest

from cberb_ros.model import OperatingPoint, ParameterError, mode_matched_point
from cberb_ros.model.averaging import (
    amplitude_detuning,
    amplitude_frequency_coefficient_hz_per_m2,
    amplitude_frequency_shift_hz,
    amplitude_frequency_shift_hz_per_m,
    amplitude_rate_error_rad_s,
)
from cberb_ros.model.inversion import rate_noise_gain_rad_s_per_hz
from cberb_ros.model.transient import LoopSettings, RateProfile, amplitude_sweep, simulate

OP = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=1e4)


def test_amplitude_shift_in_time_matches_averaging() -> None:
    sweep = amplitude_sweep(OP, [0.1e-6, 0.2e-6])
    errors = {}
    for direction, measured, predicted in (
        ("sense", sweep.sense_shift_hz, sweep.sense_averaging_hz),
        ("drive", sweep.drive_shift_hz, sweep.drive_averaging_hz),
    ):
        for k, amplitude in enumerate(sweep.amplitude_m):
            assert predicted[k] == amplitude_frequency_shift_hz(OP, direction, amplitude)
            assert predicted[k] < 0  # softening
            assert measured[k] == pytest.approx(predicted[k], rel=0.05)
        errors[direction] = measured / predicted - 1.0
    # What is left is the next order, A^4: doubling the amplitude quadruples it.
    for direction in ("sense", "drive"):
        ratio = errors[direction][1] / errors[direction][0]
        assert 3.0 < ratio < 5.0
    with pytest.raises(ParameterError):
        amplitude_sweep(OP, [])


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


def _axis_frequencies(op: OperatingPoint, a_sense: float, a_drive: float) -> tuple[float, float]:
    """(sense, drive) loop frequencies at rest, where the axes are the modes exactly."""
    loops = LoopSettings(amplitude_sense_m=a_sense, amplitude_drive_m=a_drive, pattern="axis")
    res = simulate(
        op, RateProfile("constant", 0.0), 0.15, loops=loops, steps_per_period=100,
        output_rate_hz=2000.0,
    )  # fmt: skip
    sel = res.time_s > 0.05
    sense, drive = res.loop_hz[sel].mean(axis=0)
    return float(sense), float(drive)


def test_amplitude_detuning_of_the_matched_point_and_its_trim_in_time() -> None:
    mm = mode_matched_point(vdc_sense=5.0, quality_factor=1e4)
    a = 0.2e-6
    det = amplitude_detuning(mm, a, a)
    assert det.sense_shift_hz == amplitude_frequency_shift_hz(mm, "sense", a)
    assert det.drive_shift_hz == amplitude_frequency_shift_hz(mm, "drive", a)
    assert det.detuning_hz == pytest.approx(det.split_hz, abs=1e-9)  # matched: no linear split
    assert det.detuning_hz < 0  # the drive, at the higher bias, softens more
    # In time: the loops' shifts from a vanishing amplitude (which takes the integrator's own
    # 1e-7 phase error out), drive minus sense; the rest is averaging's next order (A^4).
    base = _axis_frequencies(mm, 2e-10, 2e-10)
    sense, drive = _axis_frequencies(mm, a, a)
    measured = (drive - base[1]) - (sense - base[0])
    assert measured == pytest.approx(det.detuning_hz, rel=0.03)
    # The first-order trim of the drive bias matches the modes again at 0.2 um, to within
    # a few per cent of the detuning (second order in the trim).
    trimmed = mm.with_bias(vdc_drive=mm.vdc_drive + det.drive_bias_change_v)
    sense_t, drive_t = _axis_frequencies(trimmed, a, a)
    assert abs(drive_t - sense_t) < 0.03 * abs(det.detuning_hz)
    # Unequal amplitudes and a mismatched point: the split carries the linear one.
    off = amplitude_detuning(OP, 0.1e-6, 0.2e-6)
    linear = float(
        OP.uncoupled_frequencies_hz("drive")[0] - OP.uncoupled_frequencies_hz("sense")[0]
    )
    assert off.split_hz == pytest.approx(linear + off.detuning_hz)
    assert off.drive_bias_change_v == pytest.approx(-off.split_hz / off.drive_df_dv_hz_per_v)
    with pytest.raises(ParameterError):
        amplitude_detuning(OperatingPoint(vdc_sense=5.0), a, a)  # 0 V drive: no trim
    with pytest.raises(ParameterError):
        amplitude_detuning(mm, -1e-7, a)
