"""The transient model: linearisation, integrator convergence, loops at constant rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cberb_ros.model import OperatingPoint, ParameterError, coupled_frequencies, mode_matched_point
from cberb_ros.model.transient import (
    LoopSettings,
    RateProfile,
    TransientModel,
    free_oscillation_frequencies_hz,
    simulate,
)

SMALL_M = 2e-10  # 1/1000 of the default amplitude: the nonlinear shift is ~1e-11 relative
MISMATCHED = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0)


def test_electrostatic_force_linearises_to_the_stiffness_softening() -> None:
    model = TransientModel.from_operating_point(MISMATCHED)
    for direction, dm in (("sense", MISMATCHED.sense), ("drive", MISMATCHED.drive)):
        h = 1e-11
        slope = (
            model.electrostatic_force_n(direction, h) - model.electrostatic_force_n(direction, -h)
        ) / (2 * h)
        assert slope == pytest.approx(dm.electrostatic_k, rel=1e-7)
        assert model.electrostatic_force_n(direction, 0.0) == 0.0
        # Elastic minus the linearised electrostatic part is the eigenvalue model's stiffness.
        c = dm.com_factor
        k_lin = dm.stiffness_elastic - slope * np.outer(c, c) / MISMATCHED.stiffness_ref
        np.testing.assert_allclose(k_lin, dm.stiffness, rtol=1e-7)


@pytest.mark.parametrize("omega", [0.0, 100.0, 3000.0])
def test_linear_state_matrix_has_the_eigenfrequencies(omega: float) -> None:
    model = TransientModel.from_operating_point(MISMATCHED)
    vals = np.linalg.eigvals(model.linear_state_matrix(omega))
    f = np.sort(vals.imag[vals.imag > 0])[:2] / (2 * math.pi * MISMATCHED.time_ref_s)
    sw = coupled_frequencies(MISMATCHED, omega)
    np.testing.assert_allclose(f, [sw.lower_hz, sw.upper_hz], rtol=1e-12)


@pytest.mark.parametrize("matched", [False, True])
def test_integrator_converges_on_the_eigenfrequencies(matched: bool) -> None:
    op = mode_matched_point(vdc_sense=5.0) if matched else MISMATCHED
    omega = 100.0
    tiny = SMALL_M / 10  # the nonlinear shift of the drive mode at SMALL_M is 2e-10
    coarse = free_oscillation_frequencies_hz(op, omega, tiny, periods=50, steps_per_period=400)
    fine = free_oscillation_frequencies_hz(op, omega, tiny, periods=50, steps_per_period=800)
    np.testing.assert_allclose(coarse, fine, rtol=1e-9)
    sw = coupled_frequencies(op, omega)
    np.testing.assert_allclose(fine, [sw.lower_hz, sw.upper_hz], rtol=2e-10)


def _whole_beats(res_time: np.ndarray, split_hz: float, skip_s: float) -> np.ndarray:
    """Mask of the last whole number of beat periods after ``skip_s`` (ripple averages out)."""
    t_end = res_time[-1]
    span = t_end - skip_s
    beats = math.floor(span * split_hz)
    start = t_end - beats / split_hz if beats >= 1 else skip_s
    return np.asarray(res_time >= start)


CASES = [
    # (matched, rate rad/s): mode-matched from 1 rad/s, the 10 V / 5 V point from 30 rad/s
    (True, 1.0),
    (True, 10.0),
    (True, 100.0),
    (True, 1000.0),
    (False, 30.0),
    (False, 100.0),
    (False, 1000.0),
]


@pytest.mark.parametrize(("matched", "omega"), CASES)
def test_loops_read_the_eigenfrequencies_and_the_rate(matched: bool, omega: float) -> None:
    q = 1e4
    op = (
        mode_matched_point(vdc_sense=5.0, quality_factor=q)
        if matched
        else OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=q)
    )
    sw = coupled_frequencies(op, omega)
    split = float(sw.split_hz)
    duration = max(0.3, 1.05 / split + 0.05)
    loops = LoopSettings(amplitude_sense_m=SMALL_M, amplitude_drive_m=SMALL_M)
    res = simulate(
        op, RateProfile("constant", omega), duration, loops=loops, steps_per_period=100,
        output_rate_hz=2000.0,
    )  # fmt: skip
    assert res.pattern == ("whirl" if matched else "modal")
    sel = _whole_beats(res.time_s, split, 0.03)
    lo, hi = res.lower_hz[sel].mean(), res.upper_hz[sel].mean()
    assert lo == pytest.approx(float(sw.lower_hz), rel=1e-6)
    assert hi == pytest.approx(float(sw.upper_hz), rel=1e-6)
    assert np.all(res.whirl[sel] == 1)
    assert res.rate_estimate_rad_s[sel].mean() == pytest.approx(omega, rel=1e-3)
    # Negative rates: the sign comes from the whirl of the lower loop.
    if omega == 100.0:
        neg = simulate(
            op, RateProfile("constant", -omega), 0.1, loops=loops, steps_per_period=100,
            output_rate_hz=2000.0,
        )  # fmt: skip
        assert np.median(neg.rate_estimate_rad_s[20:]) == pytest.approx(-omega, rel=1e-2)


def test_modal_shapes_follow_the_rate_above_the_threshold_only() -> None:
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0, quality_factor=1e4)
    t0 = 0.02
    # 0 -> 30 rad/s at 0.2 um: the amplitude softening pulls the split 2.5 Hz below the
    # linear rest split, which the shape filter takes off before it inverts; the shapes
    # leave the axes once the estimate passes the threshold and approach 30 rad/s with the
    # filter's ~0.1 s time constant.
    res = simulate(
        op, RateProfile("step", 0.0, 30.0, t0_s=t0, rise_s=1e-3), 0.3, steps_per_period=100,
        output_rate_hz=2000.0,
    )  # fmt: skip
    assert res.pattern == "modal"
    assert np.all(res.shape_rate_rad_s[res.time_s < t0] == 0.0)
    assert 0.85 * 30.0 < res.shape_rate_rad_s[-1] < 1.02 * 30.0
    # 0 -> 100 rad/s at 0.2 nm: after the switch the readout is the eigenfrequencies'.
    small = LoopSettings(amplitude_sense_m=SMALL_M, amplitude_drive_m=SMALL_M)
    up = simulate(
        op, RateProfile("step", 0.0, 100.0, t0_s=t0, rise_s=1e-3), 0.3, loops=small,
        steps_per_period=100, output_rate_hz=2000.0,
    )  # fmt: skip
    late = up.time_s > 0.2
    assert up.rate_estimate_rad_s[late].mean() == pytest.approx(100.0, rel=1e-3)
    # 20 -> 0 rad/s: back on the shapes at rest once the estimate is below half the
    # threshold, and they stay there (hysteresis).
    down = simulate(
        op, RateProfile("step", 20.0, -20.0, t0_s=t0, rise_s=1e-3), 0.45, loops=small,
        steps_per_period=100, output_rate_hz=2000.0,
    )  # fmt: skip
    assert down.shape_rate_rad_s[0] == 20.0
    rest = np.flatnonzero(down.shape_rate_rad_s == 0.0)
    assert rest.size and np.all(down.shape_rate_rad_s[rest[0] :] == 0.0)
    assert rest[0] < 0.8 * down.time_s.size
    # Fixed patterns carry no shape rate.
    assert np.all(np.isnan(simulate(op, RateProfile(), 0.01, loops=LoopSettings(pattern="axis"),
                                    steps_per_period=100).shape_rate_rad_s))  # fmt: skip
    with pytest.raises(ParameterError):
        LoopSettings(modal_threshold_rad_s=-1.0)
