"""What the launch files (``launch/*.launch.py``) compute, without ROS or launch imports.

The launch files call these to turn their arguments into node namespaces, resolved topic
names and the recorder's command line; keeping them here lets the tests check them on a
machine without ``launch`` and ``launch_ros`` (neither has a wheel).
"""

from __future__ import annotations

import datetime as _dt
import re
from collections.abc import Iterable, Mapping, Sequence

from .interfaces import DIAGNOSTICS, RATE_ESTIMATE, RECORDED_TOPICS

__all__ = [
    "BOOL_CHOICES",
    "IMU_DATA_RAW_RELATIVE",
    "LaunchArgumentError",
    "absolute_namespace",
    "default_bag_dir",
    "gyro_remappings",
    "is_true",
    "node_parameters",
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
    topics: Sequence[str] = RECORDED_TOPICS,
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


def play_topics(bag_topics: Iterable[str], *, with_estimator: bool) -> list[str]:
    """The topics ``replay.launch.py`` plays: all, but not the recorded ``rate_estimate``
    when a live rate_estimator publishes a new one."""
    names = sorted(bag_topics)
    if with_estimator:
        suffix = RATE_ESTIMATE  # "/rate_estimate", also under a namespace
        names = [t for t in names if not (t == suffix or t.endswith(suffix))]
    return names
