"""Thermal force in the loops: the frequency noise is the Brownian formula's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from cberb_ros.model import OperatingPoint
from cberb_ros.model.sensitivity import brownian_frequency_psd_hz2_per_hz, modal_mass_at_com_kg
from cberb_ros.model.transient import LoopSettings, RateProfile, readout_response, simulate


def test_loop_frequency_noise_is_brownian() -> None:
    # The device itself (no scaling); a wide loop bandwidth gives many independent
    # samples in 2 s. Amplitude 0.1 um keeps the amplitude-to-frequency conversion of the
    # electrostatic nonlinearity small (at 0.2 um it adds ~9 % to the sense mode).
    q, b_hz, amplitude, fs = 1e4, 200.0, 0.1e-6, 2000.0
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=q)
    # At rest the modes of the mismatched device are the two axes: fixed axis patterns are
    # exact there (the adaptive modal filter follows a noisy rate estimate near zero rate
    # and adds noise of its own there: 7.6x the Brownian density at 0.1 um).
    loops = LoopSettings(
        amplitude_sense_m=amplitude,
        amplitude_drive_m=amplitude,
        tracker_bandwidth_hz=b_hz,
        pattern="axis",
    )
    res = simulate(
        op, RateProfile("constant", 0.0), 2.0, loops=loops, steps_per_period=100,
        output_rate_hz=fs, thermal=True, temperature_k=300.0, seed=1,
    )  # fmt: skip
    keep = res.time_s > 0.05
    for direction, series in (("sense", res.lower_hz), ("drive", res.upper_hz)):
        x = series[keep]
        f, psd = welch(x - x.mean(), fs=fs, nperseg=256)
        band = (f >= 5.0) & (f <= b_hz / 2)
        # Undo the loop's own low-pass to read the white density under it.
        measured = float(np.mean(psd[band] / np.abs(readout_response(f[band], b_hz)) ** 2))
        f0 = float(op.uncoupled_frequencies_hz(direction)[0])
        m = modal_mass_at_com_kg(op, direction)
        predicted = brownian_frequency_psd_hz2_per_hz(f0, m, q, 300.0, amplitude)
        assert measured == pytest.approx(predicted, rel=0.20)
    # And none without it: the noise above is the thermal force's.
    quiet = simulate(
        op, RateProfile("constant", 0.0), 0.2, loops=loops, steps_per_period=100,
        output_rate_hz=fs,
    )  # fmt: skip
    assert np.std(quiet.lower_hz[quiet.time_s > 0.05]) < 0.2 * np.std(res.lower_hz[keep])
