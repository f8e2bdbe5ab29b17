"""Thermal force in the loops: the frequency noise is the Brownian formula's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from cberb_ros.model import OperatingPoint
from cberb_ros.model.sensitivity import brownian_frequency_psd_hz2_per_hz, modal_mass_at_com_kg
from cberb_ros.model.transient import (
    DEFAULT_AMPLITUDE_M,
    LoopSettings,
    RateProfile,
    TransientResult,
    readout_response,
    simulate,
)


def _brownian_ratios(
    res: TransientResult,
    op: OperatingPoint,
    amplitude_m: float,
    b_hz: float,
    fs: float,
    *,
    nperseg: int,
    f_min_hz: float = 5.0,
) -> dict[str, float]:
    """Loop frequency noise density over the Brownian formula's, per mode, at rest."""
    keep = res.time_s > 0.05
    out = {}
    q = op.quality_factor
    for direction, series in (("sense", res.lower_hz), ("drive", res.upper_hz)):
        x = series[keep]
        f, psd = welch(x - x.mean(), fs=fs, nperseg=nperseg)
        band = (f >= f_min_hz) & (f <= b_hz / 2)
        # Undo the loop's own low-pass to read the white density under it.
        measured = float(np.mean(psd[band] / np.abs(readout_response(f[band], b_hz)) ** 2))
        f0 = float(op.uncoupled_frequencies_hz(direction)[0])
        m = modal_mass_at_com_kg(op, direction)
        out[direction] = measured / brownian_frequency_psd_hz2_per_hz(f0, m, q, 300.0, amplitude_m)
    return out


@pytest.mark.parametrize("pattern", ["axis", "modal"])
def test_loop_frequency_noise_is_brownian(pattern: str) -> None:
    # The device itself (no scaling); a wide loop bandwidth gives many independent
    # samples in 2 s. Amplitude 0.1 um keeps the amplitude-to-frequency conversion of the
    # electrostatic nonlinearity small.
    q, b_hz, amplitude, fs = 1e4, 200.0, 0.1e-6, 2000.0
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=q)
    # At rest the modes of the mismatched device are the two axes: fixed axis patterns are
    # exact there, and the adaptive modal filter holds them below its threshold.
    loops = LoopSettings(
        amplitude_sense_m=amplitude,
        amplitude_drive_m=amplitude,
        tracker_bandwidth_hz=b_hz,
        pattern=pattern,
    )
    res = simulate(
        op, RateProfile("constant", 0.0), 2.0, loops=loops, steps_per_period=100,
        output_rate_hz=fs, thermal=True, temperature_k=300.0, seed=1,
    )  # fmt: skip
    keep = res.time_s > 0.05
    if pattern == "modal":
        assert np.all(res.shape_rate_rad_s == 0.0)
    for ratio in _brownian_ratios(res, op, amplitude, b_hz, fs, nperseg=256).values():
        assert ratio == pytest.approx(1.0, abs=0.20)
    # And none without it: the noise above is the thermal force's.
    quiet = simulate(
        op, RateProfile("constant", 0.0), 0.2, loops=loops, steps_per_period=100,
        output_rate_hz=fs,
    )  # fmt: skip
    assert np.std(quiet.lower_hz[quiet.time_s > 0.05]) < 0.2 * np.std(res.lower_hz[keep])


def test_modal_shapes_that_follow_the_estimate_at_rest_add_noise() -> None:
    # What the threshold prevents: shapes following the estimate at any rate chase its
    # noise near rest (the split is quadratic in the rate there, the whirl sign random),
    # and the other mode's leakage into each loop moves with them. At 0.03 um the split's
    # noise straddles the rest split (at 0.1 um the next order of the amplitude softening
    # keeps it below, and the estimate reads no rate at all). When the smoothed split first
    # crosses the rest split is random: with seed 1 it does within the run (seed 2: not in
    # 0.5 s, and the two runs are the same).
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=1e4)
    std = {}
    for threshold in (0.0, 10.0):
        loops = LoopSettings(
            amplitude_sense_m=0.03e-6, amplitude_drive_m=0.03e-6, tracker_bandwidth_hz=200.0,
            pattern="modal", modal_threshold_rad_s=threshold,
        )  # fmt: skip
        res = simulate(
            op, RateProfile("constant", 0.0), 0.5, loops=loops, steps_per_period=100,
            output_rate_hz=2000.0, thermal=True, seed=1,
        )  # fmt: skip
        std[threshold] = float(np.std(res.lower_hz[res.time_s > 0.1]))
    assert std[0.0] > 3.0 * std[10.0]


@pytest.mark.slow
@pytest.mark.parametrize("amplitude", [DEFAULT_AMPLITUDE_M, 0.1e-6, 0.03e-6])
def test_loop_frequency_noise_is_brownian_over_a_long_run(amplitude: float) -> None:
    # 10 s (five times the default test, another seed), the adaptive modal filter at rest:
    # at the default 0.2 um the amplitude-to-frequency conversion of the electrostatic
    # nonlinearity is part of what is measured, and stays within the 20 %.
    q, b_hz, fs = 1e4, 200.0, 2000.0
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=q)
    loops = LoopSettings(
        amplitude_sense_m=amplitude, amplitude_drive_m=amplitude, tracker_bandwidth_hz=b_hz,
        pattern="modal",
    )  # fmt: skip
    res = simulate(
        op, RateProfile("constant", 0.0), 10.0, loops=loops, steps_per_period=100,
        output_rate_hz=fs, thermal=True, temperature_k=300.0, seed=3,
    )  # fmt: skip
    assert np.all(res.shape_rate_rad_s == 0.0)
    ratios = _brownian_ratios(res, op, amplitude, b_hz, fs, nperseg=1024, f_min_hz=2.0)
    print(f"amplitude {amplitude:g} m: density / Brownian {ratios}")
    for ratio in ratios.values():
        assert ratio == pytest.approx(1.0, abs=0.20)
