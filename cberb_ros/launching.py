"""What the launch files (``launch/*.launch.py``) compute, without ROS or launch imports.

The launch files call these to turn their arguments into node namespaces, resolved topic
names and the recorder's command line; keeping them here lets the tests check them on a
machine without ``launch`` and ``launch_ros`` (neither has a wheel).
"""

from __future__ import annotations

import ast
import datetime as _dt
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .interfaces import DIAGNOSTICS, RATE_ESTIMATE, RECORD_TOPICS

RATE_ESTIMATE_RELATIVE = RATE_ESTIMATE.lstrip("/")

__all__ = [
    "BOOL_CHOICES",
    "IMU_DATA_RAW_RELATIVE",
    "RATE_ESTIMATE_RELATIVE",
    "LAUNCH_DIR",
    "LaunchArgument",
    "LaunchArgumentError",
    "absolute_namespace",
    "argument_table",
    "declared_arguments",
    "default_bag_dir",
    "estimator_parameters_of_bag",
    "gyro_remappings",
    "is_true",
    "node_parameters",
    "play_command",
    "play_topics",
    "record_command",
    "record_topics",
    "resolve_topic",
]

# The boolean arguments' values (launch's own conditions also take 1/0 and any case).
BOOL_CHOICES = ["true", "false"]
IMU_DATA_RAW_RELATIVE = "imu/data_raw"
# The truth topics gyro_sim reads with input imu or odometry (relative names).
TRUTH_TOPICS_RELATIVE = ("truth/imu", "truth/odom")
# Topics the nodes publish under an absolute name, outside any namespace.
_ABSOLUTE_PUBLISHED = frozenset({DIAGNOSTICS})
# A ROS name token: letters, digits, underscores; not starting with a digit.
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class LaunchArgumentError(ValueError):
    """A launch argument's value that cannot be used; the message names it and why."""


def is_true(text: str) -> bool:
    """A boolean launch argument's value ("true"/"false", any case; "1"/"0")."""
    value = text.strip().lower()
    if value in ("true", "1"):
        return True
    if value in ("false", "0"):
        return False
    msg = f"{text!r} is not a boolean; allowed: true, false"
    raise LaunchArgumentError(msg)


def _check_name(name: str, what: str) -> None:
    tokens = name.strip("/").split("/")
    if (name.endswith("/") and name != "/") or "//" in name:
        msg = f"{what} {name!r}: empty name token; allowed: tokens separated by single '/'"
        raise LaunchArgumentError(msg)
    bad = [t for t in tokens if t and not _TOKEN.match(t)]
    if bad:
        msg = (
            f"{what} {name!r}: bad token {bad[0]!r}; allowed: letters, digits and '_', "
            "not starting with a digit"
        )
        raise LaunchArgumentError(msg)


def absolute_namespace(pushed: str | None, namespace: str) -> str:
    """The namespace the nodes run in: ``namespace`` under a pushed one (launch_ros' rule).

    Args:
        pushed: The namespace a bringup file pushed (``PushRosNamespace``), or None.
        namespace: The ``namespace`` argument: absolute, relative (to ``pushed``) or empty.

    Raises:
        LaunchArgumentError: Not a valid ROS namespace.
    """
    _check_name(namespace, "namespace")
    if namespace.startswith("/") or not pushed:
        joined = namespace
    else:
        joined = pushed.rstrip("/") + ("/" + namespace if namespace else "")
    joined = "/" + joined.strip("/")
    _check_name(joined, "namespace")
    return joined


def resolve_topic(name: str, namespace: str, remaps: Mapping[str, str] | None = None) -> str:
    """The absolute topic a node in ``namespace`` uses for ``name``, after ``remaps``.

    A relative name (or a remap target) resolves under ``namespace``; an absolute one stays.
    """
    target = (remaps or {}).get(name, name)
    if target.startswith("/"):
        return target
    return namespace.rstrip("/") + "/" + target


def gyro_remappings(imu_topic: str, truth_topic: str) -> list[tuple[str, str]]:
    """gyro_sim's remappings for the ``imu_topic`` and ``truth_topic`` arguments.

    ``truth_topic`` remaps both truth inputs (only the one ``input`` selects is read).

    Raises:
        LaunchArgumentError: A topic that is not a valid ROS name.
    """
    remaps: list[tuple[str, str]] = []
    if not imu_topic:
        raise LaunchArgumentError("imu_topic '': empty; allowed: a topic name")
    _check_name(imu_topic, "imu_topic")
    if imu_topic != IMU_DATA_RAW_RELATIVE:
        remaps.append((IMU_DATA_RAW_RELATIVE, imu_topic))
    if truth_topic:
        _check_name(truth_topic, "truth_topic")
        remaps += [(t, truth_topic) for t in TRUTH_TOPICS_RELATIVE]
    return remaps


def node_parameters(
    *,
    use_sim_time: bool,
    sensitive_axis: str = "",
    rate_input: str = "",
    gyro: bool,
) -> dict[str, object]:
    """The parameters a launch file sets on a node, over any ``params_file``.

    ``use_sim_time`` is always set, the same on both nodes; ``sensitive_axis`` and (for
    gyro_sim) ``input`` only when given, so a params file's values hold otherwise.
    """
    params: dict[str, object] = {"use_sim_time": use_sim_time}
    if sensitive_axis:
        params["sensitive_axis"] = sensitive_axis
    if rate_input and gyro:
        params["input"] = rate_input
    return params


def record_topics(
    namespace: str,
    remaps: Iterable[tuple[str, str]] = (),
    topics: Sequence[str] = RECORD_TOPICS,
) -> list[str]:
    """``cberb record``'s default topics as the launched nodes publish them.

    ``topics`` are the names of nodes in the root namespace; each moves into ``namespace``
    and follows the remappings, except those the nodes publish absolute (``/diagnostics``).
    """
    table = dict(remaps)
    out: list[str] = []
    for topic in topics:
        if topic in _ABSOLUTE_PUBLISHED:
            out.append(topic)
        else:
            out.append(resolve_topic(topic.lstrip("/"), namespace, table))
    return list(dict.fromkeys(out))


def default_bag_dir(now: _dt.datetime | None = None) -> str:
    """A new bag directory name for ``record:=true`` without ``bag``, as rosbag2 names them."""
    stamp = (now or _dt.datetime.now()).strftime("%Y_%m_%d-%H_%M_%S")
    return f"cberb_{stamp}"


def record_command(executable: str, bag_dir: str, topics: Sequence[str]) -> list[str]:
    """The ``cberb record`` command line (the bag directory first: ``--topics`` takes many)."""
    return [executable, "record", bag_dir, "--topics", *topics]


def _number(name: str, text: str, *, positive: bool) -> str:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        allowed = "a finite number > 0" if positive else "a finite number >= 0"
        msg = f"{name} {text!r}: allowed: {allowed}"
        raise LaunchArgumentError(msg)
    return text


def play_command(
    executable: str, bag: str, *, rate: str, delay: str, loop: bool, topics: Sequence[str]
) -> list[str]:
    """The ``cberb play`` command line of ``replay.launch.py`` (always with /clock).

    Raises:
        LaunchArgumentError: ``rate`` not a finite number > 0, ``delay`` not one >= 0.
    """
    cmd = [executable, "play", bag, "--clock", "--rate", _number("rate", rate, positive=True)]
    cmd += ["--delay", _number("delay", delay, positive=False)]
    if loop:
        cmd.append("--loop")
    return [*cmd, "--topics", *topics]


def estimator_parameters_of_bag(custom_data: Mapping[str, str]) -> dict[str, object]:
    """What rate_estimator takes at start-up to invert a bag's stream (``replay.launch.py``).

    Its ``sensitive_axis`` (a change to or from ``xyz`` is refused live) and the read-only
    settings it cannot follow from the player (``CHECKED_NAMES``: the device,
    ``quality_factor``, ``seed``, ``device_spread``), the bag's values; empty for a bag
    without the cberb_ros configuration (the estimator's own values then hold).
    """
    from .bags.config import GyroConfig
    from .bags.errors import BagError
    from .sensor.settings import CHECKED_NAMES

    try:
        params = GyroConfig.from_custom_data(custom_data).parameters()
    except BagError:
        return {}
    return {n: params[n] for n in ("sensitive_axis", *CHECKED_NAMES)}


def play_topics(bag_topics: Iterable[str], estimate_topic: str | None) -> list[str]:
    """The topics ``replay.launch.py`` plays: all of the bag's, but ``estimate_topic`` (the
    recorded ``rate_estimate`` a live rate_estimator replaces), when given."""
    return [t for t in sorted(bag_topics) if t != estimate_topic]


# --- the launch files' arguments, read without launch (docs, tests) -------------------------
# The source tree's launch/ folder (the installed files live in share/cberb_ros/launch).
LAUNCH_DIR = Path(__file__).resolve().parents[1] / "launch"


@dataclass(frozen=True)
class LaunchArgument:
    """One ``DeclareLaunchArgument`` of a launch file, as its source states it."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...]
    line: int


def _keyword(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _default_text(node: ast.expr) -> str:
    """A default as the launch file's reader knows it; substitutions in launch's syntax."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    # PathJoinSubstitution([FindPackageShare(pkg), "a", "b"]) -> $(find-pkg-share pkg)/a/b
    if (
        isinstance(node, ast.Call)
        and getattr(node.func, "id", "") == "PathJoinSubstitution"
        and node.args
        and isinstance(node.args[0], ast.List)
    ):
        parts: list[str] = []
        for part in node.args[0].elts:
            if isinstance(part, ast.Call) and getattr(part.func, "id", "") == "FindPackageShare":
                parts.append("$(find-pkg-share cberb_ros)")
            elif isinstance(part, ast.Constant) and isinstance(part.value, str):
                parts.append(part.value)
            else:
                break
        else:
            return "/".join(parts)
    msg = f"default {ast.unparse(node)!r}: not a string or a package-share path"
    raise LaunchArgumentError(msg)


def _choices(node: ast.expr | None) -> tuple[str, ...]:
    """``choices=``: a list of strings, ``BOOL_CHOICES``, or ``["", *setting(NAME).choices]``."""
    if node is None:
        return ()
    if isinstance(node, ast.Name) and node.id == "BOOL_CHOICES":
        return tuple(BOOL_CHOICES)
    if not isinstance(node, ast.List):
        raise LaunchArgumentError(f"choices {ast.unparse(node)!r}: not a list")
    out: list[str] = []
    for elt in node.elts:
        if isinstance(elt, ast.Constant) and isinstance(elt.value, str):
            out.append(elt.value)
            continue
        attr = elt.value if isinstance(elt, ast.Starred) else None
        call = attr.value if isinstance(attr, ast.Attribute) and attr.attr == "choices" else None
        if (
            isinstance(call, ast.Call)
            and getattr(call.func, "id", "") == "setting"
            and call.args
            and isinstance(call.args[0], ast.Constant)
        ):
            from .sensor.settings import setting

            out.extend(setting(str(call.args[0].value)).choices)
            continue
        raise LaunchArgumentError(f"choice {ast.unparse(elt)!r}: not a string or a setting's")
    return tuple(out)


def declared_arguments(source: str) -> list[LaunchArgument]:
    """The ``DeclareLaunchArgument(...)`` calls of a launch file's source, in order.

    Raises:
        LaunchArgumentError: A declaration without a literal name, a default or a
            description.
    """
    found: list[LaunchArgument] = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        called = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
        if called != "DeclareLaunchArgument":
            continue
        where = f"line {node.lineno}"
        if not (node.args and isinstance(node.args[0], ast.Constant)):
            raise LaunchArgumentError(f"{where}: the argument's name is not a literal")
        name = str(node.args[0].value)
        default = _keyword(node, "default_value")
        description = _keyword(node, "description")
        if default is None:
            raise LaunchArgumentError(f"{where}: argument {name!r} has no default_value")
        if not (isinstance(description, ast.Constant) and str(description.value).strip()):
            raise LaunchArgumentError(f"{where}: argument {name!r} has no literal description")
        found.append(
            LaunchArgument(
                name=name,
                default=_default_text(default),
                description=str(description.value),
                choices=_choices(_keyword(node, "choices")),
                line=node.lineno,
            )
        )
    return sorted(found, key=lambda a: a.line)


def argument_table(file_name: str, launch_dir: Path = LAUNCH_DIR) -> str:
    """The Markdown table of one launch file's arguments (README "Launch")."""
    source = (launch_dir / file_name).read_text(encoding="utf-8")
    lines = ["| argument | default | values | description |", "|---|---|---|---|"]
    for a in declared_arguments(source):
        default = f"`{a.default}`" if a.default else "(empty)"
        values = ", ".join(f"`{c}`" for c in a.choices if c)
        if "" in a.choices:
            values += ", or empty"
        description = a.description.replace("|", "\\|")
        lines.append(f"| `{a.name}` | {default} | {values} | {description} |")
    return "\n".join(lines) + "\n"
