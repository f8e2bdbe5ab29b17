"""Parameter specifications shared by gyro_sim and rate_estimator, and their validation.

Each parameter is declared with a descriptor (unit in the description, range where one is
fixed, read-only where a value is not applied live). Numeric parameters use dynamic typing
so that integers are accepted as well as doubles (``-p publish_rate:=200``); the node's
on-set callback checks type and range itself, because rclpy applies a floating-point range
only to DOUBLE values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ..interfaces import AXES
from ..model.errors import ParameterError
from ..model.parameters import DeviceParameters
from ..model.reduced import OperatingPoint
from ..sensor.noise import NoiseSettings
from ..sensor.operating import build_operating_point
from ..sensor.profiles import PROFILE_KINDS, RateProfile

__all__ = [
    "AXES",
    "BIAS_NAMES",
    "DEVICE_NAMES",
    "FOLLOWED_NAMES",
    "NOISE_NAMES",
    "ParamSpec",
    "coerce",
    "common_specs",
    "descriptor",
    "device_from",
    "noise_from",
    "operating_point_from",
    "profile_from",
]

DEVICE_NAMES = tuple(f.name for f in dataclasses.fields(DeviceParameters))
BIAS_NAMES = ("mode_match", "vdc_sense", "vdc_drive", "quality_factor")
NOISE_NAMES = ("noise", "white_noise_hz_per_sqrt_hz", "drift_hz_per_sqrt_s", "tracker_bandwidth_hz")
# What rate_estimator copies from a running gyro_sim: everything live that changes the
# inversion, its covariance or the axis it is reported on.
FOLLOWED_NAMES = ("mode_match", "vdc_sense", "vdc_drive", *NOISE_NAMES, "sensitive_axis")
OP_NAMES = frozenset((*DEVICE_NAMES, *BIAS_NAMES))


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter."""

    name: str
    default: float | int | bool | str
    description: str
    unit: str = ""
    low: float | None = None  # inclusive unless low_open
    high: float | None = None
    low_open: bool = False
    read_only: bool = False
    choices: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "integer"
        if isinstance(self.default, float):
            return "double"
        return "string"


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Descriptor: description with unit and range, read-only flag, dynamic typing for numbers."""
    text = spec.description
    if spec.unit:
        text += f" [{spec.unit}]"
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    if spec.read_only:
        text += " (read-only: set at start-up)"
    else:
        text += " (applied live)"
    d = ParameterDescriptor(description=text, read_only=spec.read_only)
    if spec.kind == "double":
        d.dynamic_typing = True  # integers are accepted too; coerce() checks the type
        if spec.low is not None and spec.high is not None:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
        bounds = []
        if spec.low is not None:
            bounds.append(f"{'>' if spec.low_open else '>='} {spec.low:g}")
        if spec.high is not None:
            bounds.append(f"<= {spec.high:g}")
        if bounds:
            d.additional_constraints = "double or integer, " + " and ".join(bounds)
        else:
            d.additional_constraints = "double or integer"
    elif spec.kind == "integer" and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    return d


def coerce(spec: ParamSpec, param: Parameter[Any]) -> float | int | bool | str:
    """The parameter's value as the spec's Python type, or ParameterError with the reason."""
    t = param.type_
    value = param.value
    if spec.kind == "double":
        if t not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
            raise ParameterError(
                f"{spec.name}={value!r} has type {t.name}; allowed: a double or an integer"
                + (f" in {spec.unit}" if spec.unit else "")
            )
        v = float(value)
        unit = f" {spec.unit}" if spec.unit else ""
        if not math.isfinite(v):
            raise ParameterError(f"{spec.name}={v!r} is not finite; allowed: a finite number{unit}")
        if spec.low is not None and (v <= spec.low if spec.low_open else v < spec.low):
            op = ">" if spec.low_open else ">="
            raise ParameterError(
                f"{spec.name}={v:g}{unit} is out of range; allowed: {op} {spec.low:g}{unit}"
            )
        if spec.high is not None and v > spec.high:
            raise ParameterError(
                f"{spec.name}={v:g}{unit} is out of range; allowed: <= {spec.high:g}{unit}"
            )
        return v
    if spec.kind == "bool":
        if t is not Parameter.Type.BOOL:
            raise ParameterError(f"{spec.name}={value!r} has type {t.name}; allowed: true or false")
        return bool(value)
    if spec.kind == "integer":
        if t is not Parameter.Type.INTEGER:
            raise ParameterError(f"{spec.name}={value!r} has type {t.name}; allowed: an integer")
        iv = int(value)
        if (spec.low is not None and iv < spec.low) or (spec.high is not None and iv > spec.high):
            raise ParameterError(
                f"{spec.name}={iv} is out of range; allowed: {spec.low:g} to {spec.high:g}"
            )
        return iv
    if t is not Parameter.Type.STRING:
        raise ParameterError(f"{spec.name}={value!r} has type {t.name}; allowed: a string")
    sv = str(value)
    if spec.choices and sv not in spec.choices:
        raise ParameterError(f"{spec.name}={sv!r}; allowed: {', '.join(spec.choices)}")
    return sv


def common_specs() -> list[ParamSpec]:
    """Device, bias, noise and frame parameters, in declaration order.

    Order matters: start-up overrides are validated one by one as they are declared, so the
    device comes before the biases and ``mode_match`` before ``vdc_drive``.
    """
    device = DeviceParameters()
    specs: list[ParamSpec] = []
    for f in dataclasses.fields(DeviceParameters):
        specs.append(
            ParamSpec(
                f.name,
                float(getattr(device, f.name)),
                f"device override: {f.metadata['doc']} (DeviceParameters.{f.name}, CLI --set)",
                unit=f.metadata["unit"],
                low=0.0,
                low_open=True,
                read_only=True,
            )
        )
    specs += [
        ParamSpec(
            "quality_factor",
            1.0e4,
            "quality factor Q of every mode (the PLL trackers lock to the undamped frequency; "
            "Q sets the mechanical bandwidth f / 2Q reported in diagnostics)",
            low=0.5,
            low_open=True,
            read_only=True,
        ),
        ParamSpec(
            "mode_match",
            True,
            "choose the drive bias that matches the drive frequency to the sense frequency at "
            "vdc_sense; vdc_drive is then not used and refuses changes",
        ),
        ParamSpec(
            "vdc_sense",
            5.0,
            "DC bias of the side (sense) electrode; 0 <= V < pull-in (34.3 V for Table 1)",
            unit="V",
        ),
        ParamSpec(
            "vdc_drive",
            10.0,
            "DC bias of the bottom (drive) electrode when mode_match is false; "
            "0 <= V < pull-in (34.3 V for Table 1)",
            unit="V",
        ),
        ParamSpec("noise", True, "tracker noise, lag and drift on; false gives the ideal sensor"),
        ParamSpec(
            "white_noise_hz_per_sqrt_hz",
            1.0e-4,
            "white frequency noise density of each mode's frequency tracker",
            unit="Hz/sqrt(Hz)",
            low=0.0,
            high=10.0,
        ),
        ParamSpec(
            "drift_hz_per_sqrt_s",
            1.0e-4,
            "frequency random walk common to both modes (thermal drift; cancels in the split)",
            unit="Hz/sqrt(s)",
            low=0.0,
            high=10.0,
        ),
        ParamSpec(
            "tracker_bandwidth_hz",
            50.0,
            "-3 dB bandwidth of each frequency tracker (lag 1/(2 pi B), noise bandwidth pi B/2)",
            unit="Hz",
            low=0.0,
            low_open=True,
            high=1.0e5,
        ),
        ParamSpec(
            "sensitive_axis",
            "x",
            "axis of the sensor frame the gyroscope measures (REP 103 frame)",
            choices=AXES,
        ),
        ParamSpec("frame_id", "imu_link", "frame_id of the published headers"),
    ]
    return specs


def device_from(config: Mapping[str, Any]) -> DeviceParameters:
    return DeviceParameters(**{name: float(config[name]) for name in DEVICE_NAMES})


def operating_point_from(config: Mapping[str, Any]) -> OperatingPoint:
    """Validated operating point of a configuration (raises PullInError / ParameterError)."""
    return build_operating_point(
        device_from(config),
        vdc_drive=float(config["vdc_drive"]),
        vdc_sense=float(config["vdc_sense"]),
        mode_match=bool(config["mode_match"]),
        quality_factor=float(config["quality_factor"]),
    )


def noise_from(config: Mapping[str, Any]) -> NoiseSettings:
    return NoiseSettings(
        enabled=bool(config["noise"]),
        white_noise_hz_per_sqrt_hz=float(config["white_noise_hz_per_sqrt_hz"]),
        drift_hz_per_sqrt_s=float(config["drift_hz_per_sqrt_s"]),
        tracker_bandwidth_hz=float(config["tracker_bandwidth_hz"]),
    )


def profile_from(config: Mapping[str, Any]) -> RateProfile:
    return RateProfile(
        kind=str(config["profile"]),
        amplitude_rad_s=float(config["profile_amplitude"]),
        period_s=float(config["profile_period"]),
        offset_rad_s=float(config["profile_offset"]),
    )


def check_vdc_drive(
    config: Mapping[str, Any],
    changed: Iterable[str],
    requested: Iterable[str],
    *,
    live: bool = True,
) -> None:
    """vdc_drive must be a valid bias; while mode_match is true it only changes with it.

    A live change of vdc_drive alone under mode_match would have no effect: it is refused
    rather than silently ignored. Set together with mode_match (one atomic request, as
    rate_estimator does when it follows gyro_sim) the value is stored for later, and so is
    a start-up value (a parameter file dumped from a running node holds both), which is
    used once mode_match is set to false.
    """
    if "vdc_drive" not in changed:
        return  # unchanged: in use it is checked with the operating point, else it waits
    # The value itself first: NaN, negative and pull-in are refused for what they are.
    build_operating_point(
        device_from(config),
        vdc_drive=float(config["vdc_drive"]),
        vdc_sense=0.0,
        mode_match=False,
        quality_factor=float(config["quality_factor"]),
    )
    if live and config["mode_match"] and "mode_match" not in set(requested):
        raise ParameterError(
            f"vdc_drive={float(config['vdc_drive']):g} V is not used while mode_match is true "
            "(the drive bias is chosen to match the modes); set mode_match to false with it"
        )


PROFILE_SPECS = [
    ParamSpec(
        "profile",
        "none",
        "built-in rate profile used until a command arrives",
        choices=PROFILE_KINDS,
    ),
    ParamSpec("profile_amplitude", 1.0, "amplitude of the built-in profile", unit="rad/s"),
    ParamSpec(
        "profile_period", 10.0, "period of the built-in profile", unit="s", low=0.0, low_open=True
    ),
    ParamSpec("profile_offset", 0.0, "offset added to the built-in profile", unit="rad/s"),
]
