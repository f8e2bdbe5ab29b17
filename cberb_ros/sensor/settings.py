"""The sensor's settings, described once: name, unit, range, default, live or not, doc.

Every other view derives from ``SETTINGS``: the nodes' parameter descriptors and on-set
validation (``cberb_ros.nodes._parameters``), the ``cberb simulate`` flags and the command
line a simulated bag records (``cberb_ros.bags.commands``), the configuration a bag carries
in its ``custom_data`` (``cberb_ros.bags.config.GyroConfig``), the operating-point keys of
the diagnostics (``cberb_ros.sensor.diagnostics``) and the parameter tables of README.md and
docs/nodes.md (``parameter_table``; a test fails when they drift). Nothing here imports ROS,
so the validation is tested without rclpy.

A setting's ``target`` says where its value goes: ``device.<field>`` (``DeviceParameters``),
``noise.<field>`` (``NoiseSettings``), ``profile.<field>`` (``RateProfile``) or a plain name
(a field of the configuration itself). Adding a setting is one entry here, the field of the
object that uses it, and its test.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any, TypeVar

from ..interfaces import RATE_INPUTS, SENSITIVE_AXES
from ..model.errors import ParameterError
from ..model.parameters import DeviceParameters
from ..model.reduced import OperatingPoint
from ..model.thermal import ThermalProperties
from .noise import NoiseSettings
from .operating import build_operating_point
from .profiles import PROFILE_KINDS, RateProfile
from .temperature import TemperatureSettings

__all__ = [
    "BIAS_NAMES",
    "CHECKED_NAMES",
    "DEVICE_NAMES",
    "ESTIMATOR",
    "FOLLOWED_NAMES",
    "GYRO_SIM",
    "MIN_PUBLISH_RATE_HZ",
    "NOISE_NAMES",
    "OP_NAMES",
    "PARTS",
    "TEMPERATURE_NAMES",
    "THERMAL_NAMES",
    "UNIT_DRAW_NAMES",
    "PROFILE_NAMES",
    "SETTINGS",
    "Setting",
    "Value",
    "build",
    "check_vdc_drive",
    "defaults",
    "device_from",
    "for_node",
    "noise_from",
    "operating_point_from",
    "parameter_table",
    "parse_assignments",
    "profile_from",
    "temperature_from",
    "thermal_from",
    "setting",
    "values_from_diagnostics",
    "values_from_options",
]

GYRO_SIM = "gyro_sim"
ESTIMATOR = "rate_estimator"
BOTH = (GYRO_SIM, ESTIMATOR)


Value = float | int | bool | str | tuple[float, ...]
_T = TypeVar("_T")


def _num(x: float) -> str:
    """A bound as written: integers in full (2147483647), other numbers in %g."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


@dataclass(frozen=True)
class Setting:
    """One setting of the sensor.

    Attributes:
        name: parameter name (ROS parameter, bag key, ``--set`` name).
        default: default value; its Python type is the setting's kind.
        doc: one line: what it is.
        unit: SI unit, "" for none.
        low, high: inclusive bounds (``low`` exclusive with ``low_open``); None: unbounded.
        live: applied to a running node; False: read-only, set at start-up.
        choices: allowed strings of a string setting.
        target: where the value goes (see the module docstring); "" means ``name``.
        nodes: the nodes that declare it.
        followed: rate_estimator copies it from a running gyro_sim.
        flag: the ``cberb simulate`` flag; "" derives it from the name (``--temperature-k``),
            None gives none (device fields go through ``--set``).
        flag_high: ``cberb simulate``'s own upper bound where it differs (offline rates).
        when: the flag is only written into a command line while this bool setting is true.
        diag_key: key under which diagnostics report it, "" for none.
        notes: what a user needs beyond the doc line (docs/nodes.md).
    """

    name: str
    default: Value
    doc: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    live: bool = True
    choices: tuple[str, ...] = ()
    target: str = ""
    nodes: tuple[str, ...] = BOTH
    followed: bool = False
    flag: str | None = ""
    flag_high: float | None = None
    when: str = ""
    diag_key: str = ""
    notes: str = ""

    @property
    def kind(self) -> str:
        """``bool``, ``integer``, ``double``, ``double_array`` or ``string``."""
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "integer"
        if isinstance(self.default, float):
            return "double"
        if isinstance(self.default, tuple):
            return "double_array"
        return "string"

    @property
    def length(self) -> int:
        """Number of values of a ``double_array`` setting (its default's), 1 otherwise."""
        return len(self.default) if isinstance(self.default, tuple) else 1

    @property
    def cli_flag(self) -> str:
        """The ``cberb simulate`` flag of a gyro_sim setting, "" where it has none."""
        if self.flag is None or GYRO_SIM not in self.nodes:
            return ""
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def read_only(self) -> bool:
        return not self.live

    @property
    def part(self) -> str:
        """The object the value goes to: ``device``, ``noise``, ``profile`` or "" (config)."""
        return self.target.split(".", 1)[0] if "." in self.target else ""

    @property
    def attribute(self) -> str:
        """The field of that object (or of the configuration) that holds the value."""
        return self.target.split(".", 1)[1] if "." in self.target else (self.target or self.name)

    # Validation --------------------------------------------------------------------------
    def bounds_text(self, high: float | None = None) -> str:
        """The allowed range in words, e.g. ``>= 0 and <= 10``."""
        hi = self.high if high is None else high
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {_num(self.low)}")
        if hi is not None:
            parts.append(f"<= {_num(hi)}")
        return " and ".join(parts)

    def check(self, value: Any, *, high: float | None = None) -> Value:
        """The value as this setting's type, or ParameterError naming it and what is allowed.

        Integers are accepted for a double (and converted); ``high`` overrides the upper
        bound (``cberb simulate``'s offline rates).
        """
        kind = self.kind
        if kind == "double_array":
            return self._check_array(value, high)
        if kind == "double":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(
                    f"{self.name}={value!r} is not a number; allowed: a double or an integer"
                    + (f" in {self.unit}" if self.unit else "")
                )
            v = float(value)
            unit = f" {self.unit}" if self.unit else ""
            if not math.isfinite(v):
                raise ParameterError(
                    f"{self.name}={v!r} is not finite; allowed: a finite number{unit}"
                )
            hi = self.high if high is None else high
            if self.low is not None and (v <= self.low if self.low_open else v < self.low):
                op = ">" if self.low_open else ">="
                raise ParameterError(
                    f"{self.name}={v:g}{unit} is out of range; allowed: {op} {self.low:g}{unit}"
                )
            if hi is not None and v > hi:
                raise ParameterError(
                    f"{self.name}={v:g}{unit} is out of range; allowed: <= {hi:g}{unit}"
                )
            return v
        if kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(f"{self.name}={value!r} is not a bool; allowed: true or false")
            return value
        if kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(
                    f"{self.name}={value!r} is not an integer; allowed: an integer"
                )
            iv = int(value)
            low = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            if not low <= iv <= hi:
                raise ParameterError(
                    f"{self.name}={iv} is out of range; allowed: {_num(low)} to {_num(hi)}"
                )
            return iv
        if not isinstance(value, str):
            raise ParameterError(f"{self.name}={value!r} is not a string; allowed: a string")
        if self.choices and value not in self.choices:
            raise ParameterError(f"{self.name}={value!r}; allowed: {', '.join(self.choices)}")
        return value

    def _check_array(self, value: Any, high: float | None) -> tuple[float, ...]:
        """A ``double_array`` value: ``length`` numbers, each in range, as a tuple of floats."""
        n = self.length
        allowed = f"allowed: {n} numbers" + (f" in {self.unit}" if self.unit else "")
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise ParameterError(f"{self.name}={value!r} is not a list of numbers; {allowed}")
        items = list(value)
        if len(items) != n:
            raise ParameterError(f"{self.name} has {len(items)} values; {allowed}")
        scalar = dataclasses.replace(self, default=0.0)
        return tuple(float(scalar.check(v, high=high)) for v in items)  # type: ignore[arg-type]

    def describe(self) -> str:
        """The parameter description a ROS user reads (``ros2 param describe``)."""
        text = self.doc
        if self.unit:
            text += f" [{self.unit}]"
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        text += " (read-only: set at start-up)" if self.read_only else " (applied live)"
        return text


def _device_settings() -> list[Setting]:
    device = DeviceParameters()
    return [
        Setting(
            f.name,
            float(getattr(device, f.name)),
            f"device override: {f.metadata['doc']} (DeviceParameters.{f.name}, CLI --set)",
            unit=f.metadata["unit"],
            low=0.0,
            low_open=True,
            live=False,
            target=f"device.{f.name}",
            flag=None,
            notes="checked against the device's physical bounds and pull-in at start-up",
        )
        for f in dataclasses.fields(DeviceParameters)
    ]


_CHOICES = {
    "axes": SENSITIVE_AXES,
    "profile_kinds": PROFILE_KINDS,
    "rate_inputs": tuple(RATE_INPUTS),
}


def _load_table() -> tuple[Setting, ...]:
    """The settings of ``settings.toml`` (every one but the device's fields), checked."""
    text = resources.files(__package__).joinpath("settings.toml").read_text(encoding="utf-8")
    known = {f.name for f in dataclasses.fields(Setting)}
    out = []
    for row in tomllib.loads(text)["setting"]:
        unknown = set(row) - known
        if unknown:
            raise ValueError(
                f"settings.toml: {row.get('name')!r} has unknown keys {sorted(unknown)}"
            )
        kw = dict(row)
        if "choices" in kw:
            kw["choices"] = _CHOICES[kw["choices"]]
        if "nodes" in kw:
            kw["nodes"] = tuple(kw["nodes"])
        if kw.get("flag") is False:
            kw["flag"] = None
        if isinstance(kw["default"], list):
            kw["default"] = tuple(float(v) for v in kw["default"])
        out.append(Setting(**kw))
    return tuple(out)


SETTINGS: tuple[Setting, ...] = (*_device_settings(), *_load_table())
"""Every setting, in declaration order: the device's fields, then ``settings.toml``'s."""

_BY_NAME = {s.name: s for s in SETTINGS}
# The timer period is an int64 of nanoseconds: rates below ~1.1e-10 Hz cannot be timed
# (rclpy raises, from a parameter callback); 1e-9 Hz is a sample per 32 years.
MIN_PUBLISH_RATE_HZ = float(_BY_NAME["publish_rate"].low or 0.0)


def setting(name: str) -> Setting:
    """The setting called ``name``, or ParameterError listing the known names."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ParameterError(f"unknown setting {name!r}; allowed: {', '.join(_BY_NAME)}") from None


def for_node(node: str) -> tuple[Setting, ...]:
    """The settings ``node`` declares, in declaration order."""
    return tuple(s for s in SETTINGS if node in s.nodes)


def _names(part: str) -> tuple[str, ...]:
    return tuple(s.name for s in SETTINGS if s.part == part)


DEVICE_NAMES = _names("device")
NOISE_NAMES = _names("noise")
PROFILE_NAMES = _names("profile")
THERMAL_NAMES = _names("thermal")
TEMPERATURE_NAMES = _names("temperature")
BIAS_NAMES = ("mode_match", "vdc_sense", "vdc_drive", "quality_factor")
# Everything that changes the operating point (and so must be checked against pull-in).
OP_NAMES = frozenset((*DEVICE_NAMES, *BIAS_NAMES))
# What rate_estimator copies from a running gyro_sim: everything live that changes the
# inversion, its covariance or the axis it is reported on.
FOLLOWED_NAMES = tuple(s.name for s in SETTINGS if s.followed)
# What rate_estimator cannot copy (read-only on both nodes, set at start-up) yet must share
# with the gyro_sim it follows to invert at the same point: compared at the start-up query.
CHECKED_NAMES = tuple(s.name for s in SETTINGS if s.read_only and s.nodes == BOTH)
# Of those, the ones only the three-axis unit uses: they draw its three devices.
UNIT_DRAW_NAMES = ("device_spread", "seed")


def defaults(node: str = GYRO_SIM) -> dict[str, Value]:
    """Name -> default of every setting ``node`` declares."""
    return {s.name: s.default for s in for_node(node)}


def _converted(s: Setting, value: Any) -> Value:
    kind = s.kind
    if kind == "double_array":
        return tuple(float(v) for v in value)
    if kind == "double":
        return float(value)
    if kind == "bool":
        return bool(value)
    if kind == "integer":
        return int(value)
    return str(value)


_FACTORIES: dict[str, Any] = {
    "device": DeviceParameters,
    "thermal": ThermalProperties,
    "noise": NoiseSettings,
    "temperature": TemperatureSettings,
    "profile": RateProfile,
}
PARTS = tuple(_FACTORIES)


def build(part: str, values: Mapping[str, Any]) -> Any:
    """The object ``part`` (``device``, ``noise``, ...) built from setting values.

    A name ``values`` lacks takes its default (a node that does not declare it).

    Raises:
        ParameterError: a value the object refuses.
    """
    kwargs = {
        s.attribute: _converted(s, values.get(s.name, s.default))
        for s in SETTINGS
        if s.part == part
    }
    return _FACTORIES[part](**kwargs)


def _built(cls: type[_T], part: str, values: Mapping[str, Any]) -> _T:
    obj = build(part, values)
    assert isinstance(obj, cls)
    return obj


def device_from(values: Mapping[str, Any]) -> DeviceParameters:
    return _built(DeviceParameters, "device", values)


def noise_from(values: Mapping[str, Any]) -> NoiseSettings:
    return _built(NoiseSettings, "noise", values)


def profile_from(values: Mapping[str, Any]) -> RateProfile:
    return _built(RateProfile, "profile", values)


def thermal_from(values: Mapping[str, Any]) -> ThermalProperties:
    return _built(ThermalProperties, "thermal", values)


def temperature_from(values: Mapping[str, Any]) -> TemperatureSettings:
    return _built(TemperatureSettings, "temperature", values)


def operating_point_from(values: Mapping[str, Any]) -> OperatingPoint:
    """Validated operating point of setting values (raises PullInError / ParameterError)."""
    return build_operating_point(
        device_from(values),
        vdc_drive=float(values["vdc_drive"]),
        vdc_sense=float(values["vdc_sense"]),
        mode_match=bool(values["mode_match"]),
        quality_factor=float(values["quality_factor"]),
    )


def part_values(obj: Any, part: str) -> dict[str, Value]:
    """Setting name -> value read back from an object built by ``build(part, ...)``."""
    return {s.name: getattr(obj, s.attribute) for s in SETTINGS if s.part == part}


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


def values_from_diagnostics(values: Mapping[str, str]) -> dict[str, Value]:
    """gyro_sim's settings that its diagnostics report, by the schema's ``diag_key``.

    The key/value pairs of a DiagnosticStatus are strings; each is read back as its
    setting's type (``true``/``false`` for a bool). Keys that do not parse are skipped.
    """
    out: dict[str, Value] = {}
    for s in for_node(GYRO_SIM):
        text = values.get(s.diag_key) if s.diag_key else None
        if text is None or s.kind == "double_array":
            continue
        try:
            if s.kind == "bool":
                out[s.name] = text == "true"
            elif s.kind == "double":
                out[s.name] = float(text)
            elif s.kind == "integer":
                out[s.name] = int(text)
            else:
                out[s.name] = text
        except ValueError:
            continue
    return out


# Docs ------------------------------------------------------------------------------------
def _fmt_default(s: Setting) -> str:
    v = s.default
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return ",".join(f"{x:g}" for x in v)
    return str(v)


def _fmt_range(s: Setting) -> str:
    if s.choices:
        return ", ".join(s.choices)
    if s.kind == "bool":
        return "true, false"
    if s.kind == "double_array":
        return f"{s.length} values, each " + (s.bounds_text() or "finite")
    return s.bounds_text() or "any finite" if s.kind != "string" else "string"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _row(s: Setting, name: str, default: str, detailed: bool) -> str:
    nodes = ", ".join(s.nodes)
    cells = [
        name,
        nodes,
        default,
        s.unit,
        _fmt_range(s),
        "yes" if s.live else "read-only",
        _cell(s.doc),
    ]
    if detailed:
        cells.append(_cell(s.notes))
    return "| " + " | ".join(cells) + " |"


def parameter_table(*, detailed: bool = False) -> str:
    """The Markdown table of both nodes' parameters, generated from ``SETTINGS``.

    README.md carries the short form (the device fields on one row), docs/nodes.md the
    detailed one (every device field, and the notes column); a test fails when either
    differs from this.
    """
    head = ["name", "nodes", "default", "unit", "range", "live", "description"]
    if detailed:
        head.append("notes")
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    device = [s for s in SETTINGS if s.part == "device"]
    for s in SETTINGS:
        if s.part == "device" and not detailed:
            if s is device[0]:
                names = ", ".join(f"`{d.name}`" for d in device)
                first = Setting(
                    "device",
                    0.0,
                    "device overrides: the DeviceParameters fields (CLI --set), SI",
                    unit="SI",
                    low=0.0,
                    low_open=True,
                    live=False,
                )
                rows.append(_row(first, names, "Table 1", detailed))
            continue
        rows.append(_row(s, f"`{s.name}`", _fmt_default(s), detailed))
    return "\n".join(rows) + "\n"


def parse_assignments(items: Iterable[str] | None, node: str = GYRO_SIM) -> dict[str, Value]:
    """``NAME=VALUE`` strings (the CLI's ``--set``) as checked setting values of ``node``.

    Booleans are ``true``/``false``; numbers as Python reads them.

    Raises:
        ParameterError: not NAME=VALUE, an unknown name, or a value the setting refuses.
    """
    known = {s.name: s for s in for_node(node)}
    out: dict[str, Value] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--set {item!r} is not NAME=VALUE")
        s = known.get(name)
        if s is None:
            raise ParameterError(
                f"unknown setting {name!r} in --set; allowed: {', '.join(sorted(known))}"
            )
        out[name] = s.check(_parse_text(s, text.strip()))
    return out


def values_from_options(
    *,
    vdc_drive: float | None,
    vdc_sense: float | None,
    mode_match: bool,
    assignments: Iterable[str] | None,
    base: Mapping[str, Any] | None = None,
) -> dict[str, Value]:
    """gyro_sim setting values from the CLI's bias options and ``--set`` items.

    One rule for every subcommand (simulate, budget, replay): ``--vdc-drive V`` chooses a
    mismatched point, without it the drive bias is matched; ``--mode-match`` says so
    explicitly and cannot come with ``--vdc-drive``. ``--set`` comes last and takes any
    gyro_sim setting. ``base`` (default: the defaults) supplies what the options leave.

    Raises:
        ParameterError: --mode-match with --vdc-drive, or a refused ``--set`` item.
    """
    if mode_match and vdc_drive is not None:
        raise ParameterError(
            f"--mode-match chooses the drive bias; --vdc-drive {vdc_drive:g} V cannot be "
            "given with it (give --vdc-drive V --vdc-sense V, or --mode-match [--vdc-sense V])"
        )
    values: dict[str, Value] = dict(defaults(GYRO_SIM) if base is None else base)
    if base is None or vdc_drive is not None or mode_match:
        values["mode_match"] = vdc_drive is None
    if vdc_drive is not None:
        values["vdc_drive"] = vdc_drive
    if vdc_sense is not None:
        values["vdc_sense"] = vdc_sense
    values.update(parse_assignments(assignments, GYRO_SIM))
    return values


def _parse_text(s: Setting, text: str) -> Any:
    kind = s.kind
    if kind == "double_array":
        parts = [p.strip() for p in text.strip("[]()").split(",")]
        try:
            return [float(p) for p in parts]
        except ValueError:
            raise ParameterError(
                f"{s.name}={text!r} is not {s.length} comma-separated numbers"
                + (f" in {s.unit}" if s.unit else "")
            ) from None
    try:
        if kind == "double":
            return float(text)
        if kind == "integer":
            return int(text)
    except ValueError:
        allowed = "a number" if kind == "double" else "an integer"
        unit = f" in {s.unit}" if s.unit else ""
        raise ParameterError(
            f"{s.name}={text!r} is not {allowed}; allowed: {allowed}{unit}"
        ) from None
    if kind == "bool":
        if text.lower() not in ("true", "false"):
            raise ParameterError(f"{s.name}={text!r}; allowed: true or false")
        return text.lower() == "true"
    return text
