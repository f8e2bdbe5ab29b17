"""The settings schema: one description, checked without rclpy, and every view derived."""

from __future__ import annotations

import dataclasses
import math

import pytest

from cberb_ros.model.errors import ParameterError
from cberb_ros.model.parameters import DeviceParameters
from cberb_ros.model.thermal import ThermalProperties
from cberb_ros.sensor import NoiseSettings, RateProfile
from cberb_ros.sensor import settings as st
from cberb_ros.sensor.temperature import TemperatureSettings


def test_names_are_unique_and_nodes_known() -> None:
    names = [s.name for s in st.SETTINGS]
    assert len(names) == len(set(names))
    for s in st.SETTINGS:
        assert set(s.nodes) <= {st.GYRO_SIM, st.ESTIMATOR}, s.name
        assert s.doc and s.kind in ("bool", "integer", "double", "double_array", "string")


def test_declaration_order_puts_device_before_biases_and_mode_match_before_vdc_drive() -> None:
    names = [s.name for s in st.for_node(st.GYRO_SIM)]
    last_device = max(names.index(n) for n in st.DEVICE_NAMES)
    assert last_device < names.index("vdc_sense")
    assert names.index("mode_match") < names.index("vdc_drive")


def test_every_target_is_a_field_of_its_object() -> None:
    factories = {
        "device": DeviceParameters,
        "thermal": ThermalProperties,
        "noise": NoiseSettings,
        "temperature": TemperatureSettings,
        "profile": RateProfile,
    }
    assert set(st.PARTS) == set(factories)
    for part, cls in factories.items():
        fields = {f.name for f in dataclasses.fields(cls)}
        # Every field of every part is a setting, and every setting a field.
        assert {s.attribute for s in st.SETTINGS if s.part == part} == fields, part


def test_defaults_build_the_default_objects() -> None:
    values = st.defaults()
    assert st.device_from(values) == DeviceParameters()
    assert st.noise_from(values) == NoiseSettings()
    assert st.profile_from(values) == RateProfile()
    for part in st.PARTS:
        obj = st.build(part, values)
        assert st.part_values(obj, part) == {
            s.name: values[s.name] for s in st.SETTINGS if s.part == part
        }


@pytest.mark.parametrize(
    ("name", "value", "needle"),
    [
        ("white_noise_hz_per_sqrt_hz", -1.0, ">= 0"),
        ("white_noise_hz_per_sqrt_hz", 11.0, "<= 10"),
        ("tracker_bandwidth_hz", 0.0, "> 0"),
        ("quality_factor", 0.5, "> 0.5"),
        ("publish_rate", math.nan, "not finite"),
        ("publish_rate", 2e4, "<= 10000"),
        ("seed", -3, "0 to 2147483647"),
        ("seed", 1.5, "not an integer"),
        ("noise", 1, "true or false"),
        ("sensitive_axis", "w", "x, y, z"),
        ("profile", "wobble", "sine"),
        ("frame_id", 3, "not a string"),
        ("vdc_sense", "5", "not a number"),
    ],
)
def test_check_refuses_with_the_name_and_what_is_allowed(
    name: str, value: object, needle: str
) -> None:
    with pytest.raises(ParameterError) as info:
        st.setting(name).check(value)
    text = str(info.value)
    assert name in text and needle in text and "allowed" in text


def test_check_accepts_and_converts() -> None:
    assert st.setting("publish_rate").check(200) == 200.0
    assert isinstance(st.setting("publish_rate").check(200), float)
    assert st.setting("publish_rate").check(5e5, high=1e6) == 5e5
    assert st.setting("seed").check(7) == 7
    assert st.setting("sensitive_axis").check("z") == "z"


def test_parse_assignments_takes_every_gyro_sim_setting() -> None:
    out = st.parse_assignments(
        ["youngs_modulus=169e9", "noise=false", "seed=4", "sensitive_axis=y", "quality_factor=2e4"]
    )
    assert out == {
        "youngs_modulus": 169e9,
        "noise": False,
        "seed": 4,
        "sensitive_axis": "y",
        "quality_factor": 2e4,
    }
    for bad, needle in (
        ("youngs_modulus", "NAME=VALUE"),
        ("nope=1", "unknown setting 'nope'"),
        ("gap=abc", "gap='abc'"),
        ("noise=maybe", "true or false"),
        ("follow_simulator=true", "unknown setting"),  # rate_estimator's, not gyro_sim's
    ):
        with pytest.raises(ParameterError, match=needle):
            st.parse_assignments([bad])


def test_check_vdc_drive_refuses_a_lone_change_under_mode_match() -> None:
    cfg = {**st.defaults(), "vdc_drive": 9.0}
    with pytest.raises(ParameterError, match="mode_match"):
        st.check_vdc_drive(cfg, {"vdc_drive"}, {"vdc_drive"}, live=True)
    st.check_vdc_drive(cfg, {"vdc_drive"}, {"vdc_drive", "mode_match"}, live=True)
    st.check_vdc_drive(cfg, {"vdc_drive"}, {"vdc_drive"}, live=False)  # a dumped file loads
    with pytest.raises(ParameterError, match="pull-in"):
        st.check_vdc_drive({**cfg, "vdc_drive": 40.0}, {"vdc_drive"}, {"vdc_drive"}, live=False)


def test_followed_and_diagnostics_keys() -> None:
    assert set(st.FOLLOWED_NAMES) == {
        "mode_match",
        "vdc_sense",
        "vdc_drive",
        *st.NOISE_NAMES,
        "sensitive_axis",
        "temperature_k",
        "temperature_compensation",
    }
    keys = [s.diag_key for s in st.SETTINGS if s.diag_key]
    assert len(keys) == len(set(keys))


def test_the_diagnostics_report_the_schema_keys() -> None:
    from cberb_ros.sensor import build_operating_point, diagnose

    op = build_operating_point(DeviceParameters(), vdc_drive=10.0, vdc_sense=5.0, mode_match=True)
    keys = dict(diagnose(op, 1.0, noise=NoiseSettings(), mode_match=True).values)
    for name in ("vdc_drive", "vdc_sense", "mode_match", "quality_factor", "noise"):
        assert st.setting(name).diag_key in keys, name
