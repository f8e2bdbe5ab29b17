"""The three-axis unit: own devices, points and streams per axis, misalignment, cross-axis."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model.errors import ParameterError, PullInError
from cberb_ros.model.inversion import mode_matched_point
from cberb_ros.model.parameters import DeviceParameters
from cberb_ros.sensor import settings as st
from cberb_ros.sensor.budget import cross_axis
from cberb_ros.sensor.measurement import FmGyroSimulator
from cberb_ros.sensor.noise import NoiseSettings
from cberb_ros.sensor.three_axis import (
    LENGTH_FIELDS,
    ThreeAxisGyro,
    axes_setup,
    misalignment_matrix,
    spread_device,
)


def _values(**kw: object) -> dict[str, object]:
    v: dict[str, object] = {**st.defaults(), "sensitive_axis": "xyz"}
    v.update(kw)
    return v


def _unit(values: dict[str, object], rate_hz: float = 1000.0) -> ThreeAxisGyro:
    return ThreeAxisGyro(
        axes_setup(values),
        st.noise_from(values),
        sample_rate_hz=rate_hz,
        seed=int(values["seed"]),  # type: ignore[call-overload]
        thermal=st.thermal_from(values),
        temperature=st.temperature_from(values),
    )


def test_spread_is_reproducible_from_the_seed_and_only_moves_lengths() -> None:
    base = DeviceParameters()
    a = [spread_device(base, 0.002, 7, i) for i in range(3)]
    assert a == [spread_device(base, 0.002, 7, i) for i in range(3)]  # one seed, one unit
    assert len({*a}) == 3  # each axis its own device
    assert a[0] != spread_device(base, 0.002, 8, 0)  # another seed, another device
    # The draws: SeedSequence(seed, spawn_key=(axis, 2)), one N(0, 1) per length field.
    z = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(1, 2))).standard_normal(9)
    for name, zi in zip(LENGTH_FIELDS, z, strict=True):
        assert getattr(a[1], name) == getattr(base, name) * (1.0 + 0.002 * zi)
    for f in dataclasses.fields(DeviceParameters):
        if f.name not in LENGTH_FIELDS:
            assert getattr(a[2], f.name) == getattr(base, f.name)
    assert spread_device(base, 0.0, 7, 0) is base


def test_each_axis_mode_matched_at_its_own_drive_bias() -> None:
    setup = axes_setup(_values(device_spread=0.002, seed=3))
    drives = [op.vdc_drive for op in setup.ops]
    assert len(set(drives)) == 3
    for dev, op in zip(setup.devices, setup.ops, strict=True):
        # Independent path: the model's matching on that device alone.
        ref = mode_matched_point(dev, vdc_sense=5.0)
        assert op.vdc_drive == pytest.approx(ref.vdc_drive, rel=1e-12)
        assert op.device == dev
    # No spread: the three gyros are the nominal one.
    flat = axes_setup(_values())
    assert all(op == st.operating_point_from(_values()) for op in flat.ops)


def test_inoperable_draws_and_pull_in_are_refused_naming_the_axis() -> None:
    with pytest.raises(ParameterError, match=r"axis x \(device_spread=0.05, seed=1\)"):
        axes_setup(_values(device_spread=0.05, seed=1))
    # A sense bias near the nominal pull-in: a drawn gyro with a lower pull-in is refused.
    with pytest.raises(PullInError, match=r"axis [xyz] .*pull-in"):
        axes_setup(_values(device_spread=0.002, seed=3, vdc_sense=34.2, mode_match=False))


def test_streams_independent_per_axis_and_the_one_axis_stream_unchanged() -> None:
    v = _values(seed=5)
    unit = _unit(v)
    w = np.zeros((4000, 3))
    mx, my, mz = unit.simulate(w)
    errs = [m.rate_estimate_rad_s for m in (mx, my, mz)]
    # Same device and rate on every axis: any correlation is the streams'.
    corr = np.corrcoef(errs)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.1)
    one = FmGyroSimulator(
        st.operating_point_from(v), st.noise_from(v), sample_rate_hz=1000.0, seed=5
    ).simulate(np.zeros(4000))
    assert not np.array_equal(one.lower_hz, mx.lower_hz)
    # The one-axis stream is what it always was: default_rng(seed) for the trackers.
    again = FmGyroSimulator(
        st.operating_point_from(v), st.noise_from(v), sample_rate_hz=1000.0, seed=5
    ).simulate(np.zeros(4000))
    assert np.array_equal(one.lower_hz, again.lower_hz)


@pytest.mark.parametrize("split", [1, 7, 1000])
def test_step_equals_simulate_bit_for_bit(split: int) -> None:
    v = _values(
        device_spread=0.002,
        seed=3,
        misalignment_std_rad=1e-3,
        temperature_compensation=True,
        temperature_rate_k_per_s=1.0,
    )
    rng = np.random.default_rng(0)
    w = np.cumsum(rng.normal(0, 0.05, (1500, 3)), axis=0)
    block = _unit(v).simulate(w)
    parts = [_unit(v)]
    stepper = parts[0]
    stepped = [stepper.step(*row) for row in w[:split]]
    rest = stepper.simulate(w[split:])
    for i in range(3):
        for field in (
            "lower_hz",
            "upper_hz",
            "whirl",
            "rate_estimate_rad_s",
            "valid",
            "temperature_k",
        ):
            head = np.array([getattr(s[i], field) for s in stepped])
            got = np.concatenate([head, getattr(rest[i], field)])
            assert np.array_equal(got, getattr(block[i], field)), (i, field)


def test_misalignment_matrix_and_its_cross_axis_error_in_the_estimates() -> None:
    angles = (1e-3, -2e-3, 3e-3, 0.0, -1e-3, 5e-4)
    m = misalignment_matrix(angles, 0.0, 0)
    assert_allclose(
        np.array(m),
        [[1.0, 1e-3, -2e-3], [3e-3, 1.0, 0.0], [-1e-3, 5e-4, 1.0]],
        rtol=0,
        atol=0,
    )
    drawn = misalignment_matrix((0.0,) * 6, 1e-3, 9)
    z = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(2, 3))).standard_normal(2)
    assert drawn[2][0] == 1e-3 * z[0] and drawn[2][1] == 1e-3 * z[1]
    # The ideal sensor inverts exactly: a body rate about y alone reads m_xy w on x.
    v = _values(noise=False, misalignment_rad=angles)
    unit = _unit(v)
    w = np.zeros((3, 3))
    w[:, 1] = [0.5, 2.0, -4.0]
    mx, my, mz = unit.simulate(w)
    assert_allclose(mx.rate_estimate_rad_s, 1e-3 * w[:, 1], rtol=1e-6)
    assert_allclose(mz.rate_estimate_rad_s, 5e-4 * w[:, 1], rtol=1e-6)
    assert_allclose(my.rate_estimate_rad_s, w[:, 1], rtol=1e-9)
    # The budget's cross-axis error: rate error per rad/s on the other axes = m_ij (unit
    # scale factor of the ideal inversion), and the worst direction hypot(m_ij, m_ik).
    setup = axes_setup(v)
    c = cross_axis(setup)
    assert_allclose(c["x"]["y"], 1e-3, rtol=1e-6)
    assert_allclose(c["x"]["z"], -2e-3, rtol=1e-6)
    assert_allclose(c["y"]["x"], 3e-3, rtol=1e-6)
    assert c["y"]["z"] == 0.0
    assert_allclose(c["z"]["worst"], np.hypot(1e-3, 5e-4), rtol=1e-6)


def test_unit_refuses_bad_body_rates() -> None:
    unit = _unit(_values())
    with pytest.raises(ParameterError, match=r"\(n, 3\)"):
        unit.simulate(np.zeros(5))
    with pytest.raises(ParameterError, match="not finite"):
        unit.simulate(np.array([[0.0, np.nan, 0.0]]))


def test_cberb_budget_reports_each_gyro_and_its_cross_axis_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import json

    from cberb_ros import cli

    code = cli.main(
        [
            "budget",
            "--set",
            "sensitive_axis=xyz",
            "--set",
            "device_spread=0.002",
            "--set",
            "seed=3",
            "--set",
            "misalignment_rad=1e-3,0,0,-2e-3,0,5e-4",
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    axes = json.loads(out)["axes"]
    setup = axes_setup(
        _values(device_spread=0.002, seed=3, misalignment_rad=(1e-3, 0, 0, -2e-3, 0, 5e-4))
    )
    for i, a in enumerate("xyz"):
        assert axes[a]["vdc_drive_v"] == setup.ops[i].vdc_drive
        assert axes[a]["misalignment_rad"] == list(setup.angles_rad(i))
    # Closed form: m_ij times a unit scale factor (mode-matched, 10 rad/s).
    assert_allclose(axes["x"]["cross_axis_rad_s_per_rad_s"]["y"], 1e-3, rtol=1e-6)
    assert_allclose(axes["y"]["cross_axis_rad_s_per_rad_s"]["z"], -2e-3, rtol=1e-6)
    assert_allclose(axes["z"]["cross_axis_worst_rad_s_per_rad_s"], 5e-4, rtol=1e-6)
    assert axes["x"]["cross_axis_rad_s_per_rad_s"]["z"] == 0.0


def test_each_gyro_feels_the_acceleration_in_its_own_frame_bit_for_bit() -> None:
    """A specific force in the sensor frame reaches gyro i as the one-axis gyro on axis i
    feels it; step and simulate agree bit for bit under a per-sample force."""
    v = _values(noise=False, device_spread=0.002, seed=3)
    setup = axes_setup(v)
    unit = _unit(v)
    n = 50
    w = np.tile([2.0, -1.0, 0.5], (n, 1))
    acc = np.column_stack([np.linspace(-20, 20, n), np.full(n, 3.0), np.full(n, 9.81)])
    ms = unit.simulate(w, acc)
    errors = []
    for i, a in enumerate("xyz"):
        one = FmGyroSimulator(
            setup.ops[i], NoiseSettings(enabled=False), sample_rate_hz=1000.0, sensitive_axis=a
        ).simulate(w[:, i], acc)
        np.testing.assert_array_equal(ms[i].rate_estimate_rad_s, one.rate_estimate_rad_s)
        errors.append(ms[i].rate_estimate_rad_s - w[:, i])
    assert not np.allclose(errors[0], errors[2], rtol=0.1)  # another frame, another error
    v2 = _values(device_spread=0.002, seed=3)
    a_block = _unit(v2).simulate(w, acc)
    stepper = _unit(v2)
    stepped = [stepper.step(*w[k], tuple(acc[k])) for k in range(n)]
    for i in range(3):
        assert np.array_equal([s[i].lower_hz for s in stepped], a_block[i].lower_hz)
        assert np.array_equal(
            [s[i].rate_estimate_rad_s for s in stepped], a_block[i].rate_estimate_rad_s
        )
