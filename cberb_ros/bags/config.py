"""The gyro topics and the configuration record every bag carries (ROS-free).

A bag made by ``cberb simulate`` or ``cberb record`` stores, in metadata.yaml
``custom_data`` (and in the MCAP ``rosbag2`` metadata record), everything needed to
rebuild the operating point and re-run the measurement model, so replay needs no other
input:

==========================  =================================================================
key                         value (all strings, as rosbag2 requires)
==========================  =================================================================
``cberb_ros.format``        layout version of these keys, ``"2"`` (``"1"``: no error sources)
``cberb_ros.version``       package version that made the bag
``cberb_ros.source``        ``simulate`` (``cberb simulate``) or ``record`` (``cberb record``)
``cberb_ros.parameters``    JSON object: the gyro_sim parameter set, by parameter name (device
                            fields, ``quality_factor``, ``mode_match``, ``vdc_sense``,
                            ``vdc_drive``, noise settings, ``sensitive_axis``, ``frame_id``,
                            ``publish_rate``, ``seed``, ``input``, ``truth_timeout_s``, the
                            ``profile*`` parameters)
``cberb_ros.operating_point``  JSON object, derived (for readers; not needed by replay):
                            ``vdc_drive_v`` and ``vdc_sense_v`` actually applied (with
                            ``mode_match`` the matched drive bias), rest frequencies and split;
                            for ``xyz`` also ``axes``: the same per gyro, and its
                            ``misalignment_rad``
``cberb_ros.command``       the command line that made the bag
==========================  =================================================================

JSON floats are written with ``repr`` precision, so the operating point and the noise are
rebuilt bit for bit.
"""

from __future__ import annotations

import contextlib
import json
import math
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cberb_ros import __version__
from cberb_ros.bags.errors import BagError
from cberb_ros.interfaces import AXES, SENSITIVE_AXES, THREE_AXES
from cberb_ros.model.errors import CberbError
from cberb_ros.model.gyroscopic import coupled_frequencies
from cberb_ros.model.parameters import DeviceParameters
from cberb_ros.model.reduced import OperatingPoint
from cberb_ros.model.thermal import ThermalProperties
from cberb_ros.sensor.noise import NoiseSettings
from cberb_ros.sensor.operating import build_operating_point, max_rate_rad_s
from cberb_ros.sensor.profiles import RateProfile
from cberb_ros.sensor.settings import (
    DEVICE_NAMES,
    GYRO_SIM,
    PARTS,
    build,
    defaults,
    for_node,
    setting,
)
from cberb_ros.sensor.temperature import TemperatureSettings
from cberb_ros.sensor.three_axis import AxesSetup, axes_setup

# --- custom_data keys ---------------------------------------------------------------------
KEY_FORMAT = "cberb_ros.format"
KEY_VERSION = "cberb_ros.version"
KEY_SOURCE = "cberb_ros.source"
KEY_PARAMETERS = "cberb_ros.parameters"
KEY_OPERATING_POINT = "cberb_ros.operating_point"
KEY_COMMAND = "cberb_ros.command"
FORMAT_VERSION = "2"
# Bags of layout 1 predate the physical error sources: a parameter they do not carry had no
# effect then, so it reads back as "off" (not as today's default), and they replay as made.
LEGACY_VALUES = {
    "1": {
        "thermomechanical_noise": False,
        "bias_noise_v_per_sqrt_hz": 0.0,
        "bias_flicker_v": 0.0,
        "bias_drift_v_per_sqrt_s": 0.0,
    }
}
SOURCES = ("simulate", "record")


def _default(name: str) -> Any:
    return setting(name).default


def _from_json(name: str, value: Any) -> Any:
    """JSON has one number type: an integral float stands for an integer setting's value."""
    if setting(name).kind == "integer" and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


@dataclass(frozen=True)
class GyroConfig:
    """What made a bag: operating point, noise, sampling, seed, profile (gyro_sim parameters).

    Field names are gyro_sim's parameter names (``device`` expands to its fields), so a
    configuration read from a running node and one written by ``cberb simulate`` are the
    same record.
    """

    device: DeviceParameters = field(default_factory=DeviceParameters)
    mode_match: bool = _default("mode_match")
    vdc_sense: float = _default("vdc_sense")
    vdc_drive: float = _default("vdc_drive")
    quality_factor: float = _default("quality_factor")
    noise: NoiseSettings = field(default_factory=NoiseSettings)
    publish_rate: float = _default("publish_rate")
    seed: int = _default("seed")
    sensitive_axis: str = _default("sensitive_axis")
    device_spread: float = _default("device_spread")
    misalignment_rad: tuple[float, ...] = _default("misalignment_rad")
    misalignment_std_rad: float = _default("misalignment_std_rad")
    frame_id: str = _default("frame_id")
    rate_input: str = _default("input")
    truth_timeout_s: float = _default("truth_timeout_s")
    profile: RateProfile = field(default_factory=RateProfile)
    thermal: ThermalProperties = field(default_factory=ThermalProperties)
    temperature: TemperatureSettings = field(default_factory=TemperatureSettings)
    version: str = __version__
    source: str = "simulate"
    command: str = ""

    def __post_init__(self) -> None:
        """Check the fields replay depends on."""
        if self.sensitive_axis not in SENSITIVE_AXES:
            msg = f"sensitive_axis={self.sensitive_axis!r}; allowed: {', '.join(SENSITIVE_AXES)}"
            raise BagError(msg)
        if not (math.isfinite(self.publish_rate) and self.publish_rate > 0):
            msg = f"publish_rate={self.publish_rate!r} Hz; allowed: a finite rate > 0"
            raise BagError(msg)

    @property
    def axis_index(self) -> int:
        """0, 1 or 2 for the sensitive axis (0 for xyz: its first gyro's)."""
        return AXES.index(self.sensitive_axis[0])

    @property
    def three_axes(self) -> bool:
        """The three-axis unit (``sensitive_axis`` xyz)."""
        return self.sensitive_axis == THREE_AXES

    def axes_setup(self) -> AxesSetup:
        """The three-axis unit's devices, points and misalignment (``sensor.three_axis``).

        Raises:
            PullInError, ParameterError: a gyro that cannot run, naming its axis.
        """
        return axes_setup(self.parameters())

    def operating_point(self) -> OperatingPoint:
        """The operating point (cached by ``build_operating_point``).

        Raises:
            PullInError, ParameterError: The biases are not a valid operating point.
        """
        return build_operating_point(
            self.device,
            vdc_drive=self.vdc_drive,
            vdc_sense=self.vdc_sense,
            mode_match=self.mode_match,
            quality_factor=self.quality_factor,
        )

    # --- gyro_sim parameters --------------------------------------------------------------

    def parameters(self) -> dict[str, Any]:
        """The gyro_sim parameter set (name -> value) of this configuration."""
        out: dict[str, Any] = {}
        for s in for_node(GYRO_SIM):
            holder = getattr(self, s.part) if s.part else self
            out[s.name] = getattr(holder, s.attribute)
        return out

    @classmethod
    def from_parameters(
        cls,
        params: Mapping[str, Any],
        *,
        source: str = "record",
        command: str = "",
        version: str = "",
    ) -> GyroConfig:
        """A configuration from gyro_sim parameter values; missing names take the defaults.

        Each value is checked against its setting (type and range), then the device, noise
        and profile are built from them.

        Raises:
            BagError: A value has the wrong type or is out of range.
        """
        values = defaults(GYRO_SIM)
        values.update({k: v for k, v in params.items() if k in values})
        try:
            checked = {name: setting(name).check(_from_json(name, v)) for name, v in values.items()}
            parts: dict[str, Any] = {p: build(p, checked) for p in PARTS}
            top: dict[str, Any] = {
                s.attribute: checked[s.name] for s in for_node(GYRO_SIM) if not s.part
            }
            return cls(
                **parts,
                **top,
                version=version or __version__,
                source=source,
                command=command,
            )
        except BagError:
            raise
        except (CberbError, TypeError, ValueError, KeyError) as exc:
            msg = f"bad gyro configuration: {exc}"
            raise BagError(msg) from None

    # --- custom_data ----------------------------------------------------------------------

    def custom_data(self) -> dict[str, str]:
        """The ``custom_data`` entries of a bag made with this configuration."""
        out = {
            KEY_FORMAT: FORMAT_VERSION,
            KEY_VERSION: self.version,
            KEY_SOURCE: self.source,
            KEY_PARAMETERS: json.dumps(self.parameters(), sort_keys=True),
            KEY_COMMAND: self.command,
        }
        # An invalid point is refused where it is used; the record itself stays readable.
        with contextlib.suppress(CberbError):
            summary: dict[str, Any] = dict(operating_point_summary(self.operating_point()))
            if self.three_axes:
                setup = self.axes_setup()
                summary["axes"] = {
                    a: {
                        **operating_point_summary(op),
                        "misalignment_rad": list(setup.angles_rad(i)),
                    }
                    for i, (a, op) in enumerate(zip(AXES, setup.ops, strict=True))
                }
            out[KEY_OPERATING_POINT] = json.dumps(summary)
        return out

    @classmethod
    def from_custom_data(cls, custom: Mapping[str, str], *, where: str = "bag") -> GyroConfig:
        """The configuration a bag carries.

        Raises:
            BagError: The bag has no cberb_ros configuration, or it is malformed.
        """
        text = custom.get(KEY_PARAMETERS)
        if not text:
            msg = (
                f"{where}: no {KEY_PARAMETERS!r} in the bag's custom_data; it was not made by "
                "cberb simulate or cberb record, so its operating point is unknown"
            )
            raise BagError(msg)
        try:
            params = json.loads(text)
        except json.JSONDecodeError as exc:
            msg = f"{where}: {KEY_PARAMETERS} is not JSON: {exc}"
            raise BagError(msg) from None
        if not isinstance(params, dict):
            msg = f"{where}: {KEY_PARAMETERS} is not a JSON object"
            raise BagError(msg)
        legacy = LEGACY_VALUES.get(custom.get(KEY_FORMAT, FORMAT_VERSION), {})
        params = {**legacy, **params}
        return cls.from_parameters(
            params,
            source=custom.get(KEY_SOURCE, ""),
            command=custom.get(KEY_COMMAND, ""),
            version=custom.get(KEY_VERSION, ""),
        )


def operating_point_summary(op: OperatingPoint) -> dict[str, float]:
    """The applied biases and rest frequencies of an operating point (JSON-ready)."""
    zero = coupled_frequencies(op, 0.0)
    return {
        "vdc_drive_v": float(op.vdc_drive),
        "vdc_sense_v": float(op.vdc_sense),
        "quality_factor": float(op.quality_factor),
        "zero_rate_lower_hz": float(zero.lower_hz),
        "zero_rate_upper_hz": float(zero.upper_hz),
        "zero_rate_split_hz": float(zero.split_hz),
        "max_rate_rad_s": float(max_rate_rad_s(op)),
    }


def command_line(argv: Sequence[str]) -> str:
    """A shell-quoted command line."""
    return shlex.join(list(argv))


__all__ = [
    "DEVICE_NAMES",
    "KEY_COMMAND",
    "KEY_FORMAT",
    "KEY_OPERATING_POINT",
    "KEY_PARAMETERS",
    "KEY_SOURCE",
    "KEY_VERSION",
    "GyroConfig",
    "command_line",
    "operating_point_summary",
]
