"""What a replay needs from a bag besides the frequencies: which topics, which operating point.

**Topics** are found by type and name, so remapped and namespaced names work: the
frequencies are the ``Vector3Stamped`` topic whose name ends in ``modal_frequencies`` (or,
when none does, the one ``Vector3Stamped`` topic that is not a command or an applied rate);
its namespace then picks the command (``spin_rate_cmd``), the applied rate
(``spin_rate_applied``: the truth gyro_sim applied, preferred over the command where it has
messages), ``rate_estimate`` and gyro_sim's own ``Imu`` (``imu/data_raw``, or the one other
``Imu`` topic: a remapped ``/imu/data``). ``--topics``
restricts the search when a bag holds several gyros.

**The operating point** comes from the first of: the bag's ``custom_data``
(``cberb_ros.parameters``, written by ``cberb simulate`` and ``cberb record``); gyro_sim's
recorded ``/diagnostics`` (its status, the first one in the bag; device fields, noise
densities, seed and profile take the defaults); gyro_sim's recorded ``/parameter_events``
(new and changed parameters logged up to the first frequency sample, over the defaults);
the command-line flags alone. Flags given with a bag source override it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cberb_ros.bags.cdr import typestore
from cberb_ros.bags.config import KEY_PARAMETERS, GyroConfig
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.reader import BagReader, TopicInfo
from cberb_ros.interfaces import (
    AXES,
    DIAGNOSTIC_ARRAY,
    DIAGNOSTICS,
    GYRO_SIM_NODE,
    GYRO_STATUS_SUFFIX,
    IMU,
    IMU_DATA_RAW,
    MODAL_FREQUENCIES,
    RATE_ESTIMATE,
    SPIN_RATE_APPLIED,
    SPIN_RATE_CMD,
    TOPIC_TYPES,
    VECTOR3_STAMPED,
)
from cberb_ros.model.errors import CberbError
from cberb_ros.sensor.settings import GYRO_SIM, for_node, parse_assignments, values_from_diagnostics

PARAMETER_EVENT = "rcl_interfaces/msg/ParameterEvent"
PARAMETER_EVENTS = "/parameter_events"
# rcl_interfaces/msg/ParameterType values this package's settings use.
_BOOL, _INTEGER, _DOUBLE, _STRING, _DOUBLE_ARRAY = 1, 2, 3, 4, 8
_GYRO_NODE_NAME = GYRO_SIM_NODE.lstrip("/")
# Settings only gyro_sim declares: they tell its parameter events from rate_estimator's.
_GYRO_ONLY = frozenset(s.name for s in for_node(GYRO_SIM) if s.nodes == (GYRO_SIM,))

SOURCES = ("custom_data", "diagnostics", "parameter_events", "flags")


@dataclass(frozen=True)
class GyroTopics:
    """The topics of one gyro in a bag (None where the bag has none)."""

    frequencies: str
    namespace: str
    command: str | None = None
    rate_estimate: str | None = None
    imu: str | None = None
    diagnostics: str | None = None
    parameter_events: str | None = None
    applied: str | None = None

    def truth(self, counts: Mapping[str, int]) -> str | None:
        """The topic of the rate to score against: the applied rate where it has messages
        (the truth the model was given, clamped), else the command topic (None: neither)."""
        if self.applied is not None and counts.get(self.applied):
            return self.applied
        return self.command

    def by_role(self) -> dict[str, str | None]:
        """Found topic per canonical gyro topic name (``/modal_frequencies`` ...)."""
        return {
            SPIN_RATE_CMD: self.command,
            SPIN_RATE_APPLIED: self.applied,
            MODAL_FREQUENCIES: self.frequencies,
            IMU_DATA_RAW: self.imu,
            RATE_ESTIMATE: self.rate_estimate,
            DIAGNOSTICS: self.diagnostics,
        }


def _leaf_matches(topic: str, leaf: str) -> bool:
    """``topic`` is ``leaf`` in some namespace (``/a/b/imu/data_raw`` for ``imu/data_raw``)."""
    return topic == "/" + leaf or topic.endswith("/" + leaf)


def _pick(candidates: Sequence[str], preferred: str) -> str | None:
    if preferred in candidates:
        return preferred
    return candidates[0] if len(candidates) == 1 else None


def axes_in(topics: Mapping[str, TopicInfo]) -> tuple[str, ...]:
    """The axes whose ``modal_frequencies/<axis>`` a bag holds (a three-axis unit's)."""
    return tuple(
        a
        for a in AXES
        if any(
            _leaf_matches(t, f"modal_frequencies/{a}") and i.msgtype == VECTOR3_STAMPED
            for t, i in topics.items()
        )
    )


def find_gyro_topics(
    topics: Mapping[str, TopicInfo],
    chosen: Sequence[str] | None,
    where: str,
    *,
    axis: str | None = None,
) -> GyroTopics:
    """The gyro topics of a bag, found by type and name.

    Args:
        topics: The bag's topics.
        chosen: Topics to choose among (``--topics``); None: all of the bag's.
        where: The bag, for messages.
        axis: One gyro of a three-axis unit: its ``modal_frequencies/<axis>``.

    Raises:
        BagError: No frequency topic, several without a choice, or a gyro topic of the
            wrong type.
    """
    if chosen:
        names = [t if t.startswith("/") else "/" + t for t in chosen]
        if unknown := [t for t in names if t not in topics]:
            msg = f"{where}: --topics {unknown} not in the bag (topics: {sorted(topics)})"
            raise BagError(msg)
    else:
        names = list(topics)
    leaves = {t: t.lstrip("/") for t in TOPIC_TYPES}
    for name in names:  # a gyro name with a foreign type is a mistake worth naming
        for canonical, leaf in leaves.items():
            expected = TOPIC_TYPES[canonical]
            got = topics[name].msgtype
            if _leaf_matches(name, leaf) and got != expected:
                msg = f"{where}: topic {name} has type {got}, not {expected}"
                raise BagError(msg)
    vectors = [t for t in names if topics[t].msgtype == VECTOR3_STAMPED]
    freq_leaf = "modal_frequencies" if axis is None else f"modal_frequencies/{axis}"
    by_name = [t for t in vectors if _leaf_matches(t, freq_leaf)]
    if axis is not None and not by_name:
        msg = f"{where}: no {freq_leaf} topic (gyro {axis} of a three-axis unit)"
        raise BagError(msg)
    if not by_name and (unit := axes_in({t: topics[t] for t in names})):
        msg = (
            f"{where}: a three-axis unit's frequencies (axes {', '.join(unit)}); replay "
            "each axis (cberb replay does, or give --axis)"
        )
        raise BagError(msg)
    if not by_name:
        by_name = [
            t
            for t in vectors
            if not (_leaf_matches(t, "spin_rate_cmd") or _leaf_matches(t, "spin_rate_applied"))
        ]
    if not by_name:
        missing = [t for t in TOPIC_TYPES if not any(_leaf_matches(n, leaves[t]) for n in names)]
        msg = (
            f"{where}: no {MODAL_FREQUENCIES} topic, nothing to invert (missing gyro topics "
            f"{missing}; topics in the bag: {sorted(topics) or 'none'})"
        )
        raise BagError(msg)
    if len(by_name) > 1:
        msg = (
            f"{where}: several gyros' frequencies {sorted(by_name)}; choose one with "
            f"--topics {sorted(by_name)[0]} (and its other topics)"
        )
        raise BagError(msg)
    freq = by_name[0]
    ns = freq.removesuffix(freq_leaf) if _leaf_matches(freq, freq_leaf) else ""
    ns = ns or (freq.rsplit("/", 1)[0] + "/")
    imus = [t for t in names if topics[t].msgtype == IMU]
    commands = [t for t in vectors if _leaf_matches(t, "spin_rate_cmd")]
    applied = [t for t in vectors if _leaf_matches(t, "spin_rate_applied")]
    estimates = [t for t in imus if _leaf_matches(t, "rate_estimate")]
    raw = [t for t in imus if _leaf_matches(t, "imu/data_raw")]
    if not raw:
        raw = [t for t in imus if t not in estimates]
    if chosen:
        # Roles --topics leaves open: the gyro's own names in its namespace.
        for found, leaf, msgtype in (
            (commands, "spin_rate_cmd", VECTOR3_STAMPED),
            (applied, "spin_rate_applied", VECTOR3_STAMPED),
            (estimates, "rate_estimate", IMU),
            (raw, "imu/data_raw", IMU),
        ):
            if not found and ns + leaf in topics and topics[ns + leaf].msgtype == msgtype:
                found.append(ns + leaf)
    every = list(topics)  # shared topics are found in the whole bag
    diags = [t for t in every if topics[t].msgtype == DIAGNOSTIC_ARRAY]
    events = [t for t in every if topics[t].msgtype == PARAMETER_EVENT]
    return GyroTopics(
        frequencies=freq,
        namespace=ns,
        command=_pick(commands, ns + "spin_rate_cmd"),
        rate_estimate=_pick(estimates, ns + "rate_estimate"),
        imu=_pick(raw, ns + "imu/data_raw"),
        diagnostics=_pick(diags, DIAGNOSTICS),
        parameter_events=_pick(events, PARAMETER_EVENTS),
        applied=_pick(applied, ns + "spin_rate_applied"),
    )


# --- the operating point ------------------------------------------------------------------


@dataclass(frozen=True)
class OperatingPointFlags:
    """``cberb replay`` flags that give or override the operating point."""

    vdc_drive: float | None = None
    vdc_sense: float | None = None
    mode_match: bool = False
    assignments: tuple[str, ...] = ()

    @property
    def given(self) -> bool:
        """Whether any flag was given."""
        return (
            self.vdc_drive is not None
            or self.vdc_sense is not None
            or self.mode_match
            or bool(self.assignments)
        )

    def values(self) -> dict[str, Any]:
        """The settings the flags give (``cberb simulate``'s rules for the biases).

        Raises:
            BagError: ``--mode-match`` with ``--vdc-drive``, or a bad ``--set``.
        """
        if self.mode_match and self.vdc_drive is not None:
            msg = (
                f"--mode-match chooses the drive bias; --vdc-drive {self.vdc_drive:g} V cannot "
                "be given with it (give --vdc-drive V --vdc-sense V, or --mode-match "
                "[--vdc-sense V])"
            )
            raise BagError(msg)
        out: dict[str, Any] = {}
        if self.vdc_drive is not None:
            out["mode_match"] = False
            out["vdc_drive"] = self.vdc_drive
        if self.mode_match:
            out["mode_match"] = True
        if self.vdc_sense is not None:
            out["vdc_sense"] = self.vdc_sense
        try:
            out.update(parse_assignments(self.assignments, GYRO_SIM))
        except CberbError as exc:
            raise BagError(str(exc)) from None
        return out


@dataclass(frozen=True)
class ResolvedConfig:
    """The configuration a replay uses, where it came from, and what to tell the user."""

    config: GyroConfig
    source: str
    profile_known: bool
    notes: tuple[str, ...] = field(default=())


def resolve_config(
    reader: BagReader, topics: GyroTopics, flags: OperatingPointFlags | None = None
) -> ResolvedConfig:
    """The operating point of a bag: custom_data, diagnostics, parameter events or flags.

    Raises:
        BagError: None of them gives it (the message names what is missing and the flags
            that supply it), or the values are not a valid configuration.
    """
    flags = flags or OperatingPointFlags()
    over = flags.values()
    where = str(reader.path)
    base: dict[str, Any] | None = None
    source = ""
    notes: list[str] = []
    profile_known = False
    meta: dict[str, str] = {}
    custom = reader.read_custom_data()
    if custom.get(KEY_PARAMETERS):
        bag_config = GyroConfig.from_custom_data(custom, where=where)
        base, source, profile_known = bag_config.parameters(), "custom_data", True
        meta = {
            "source": bag_config.source,
            "command": bag_config.command,
            "version": bag_config.version,
        }
    why: list[str] = [f"no {KEY_PARAMETERS!r} in custom_data"]
    if base is None:
        found, why_not = _from_diagnostics(reader, topics)
        if found is not None:
            base, source = found, "diagnostics"
            notes.append(f"operating point from gyro_sim's {topics.diagnostics} (its first status)")
        else:
            why.append(why_not)
    if base is None:
        found, why_not, changes = _from_parameter_events(reader, topics)
        if found is not None:
            base, source = found, "parameter_events"
            profile_known = "profile" in found
            notes.append(f"operating point from {topics.parameter_events}")
            notes += changes
        else:
            why.append(why_not)
    if base is None and not flags.given:
        msg = (
            f"{where}: operating point unknown: {'; '.join(why)}; give it with --vdc-sense V "
            "and --vdc-drive V (or --mode-match), device fields with --set NAME=VALUE"
        )
        raise BagError(msg)
    values = dict(base or {})
    values.update(over)
    if flags.given:
        source = f"{source}+flags" if source else "flags"
        profile_known = profile_known or "profile" in over
    config = GyroConfig.from_parameters(
        values,
        source=meta.get("source", "record"),
        command=meta.get("command", ""),
        version=meta.get("version", ""),
    )
    return ResolvedConfig(config, source, profile_known, tuple(notes))


def _deserialize(payload: bytes, msgtype: str) -> Any | None:
    try:
        return typestore().deserialize_cdr(bytes(payload), msgtype)
    except Exception:  # rosbags raises assorted errors on a foreign or broken message
        return None


def _node_of(status_name: str) -> str:
    return status_name.split(":", 1)[0].strip()


def _in_namespace(node_fqn: str, namespace: str) -> bool:
    parent = node_fqn.rsplit("/", 1)[0] + "/"
    return parent == (namespace if namespace.startswith("/") else "/" + namespace)


def _from_diagnostics(reader: BagReader, topics: GyroTopics) -> tuple[dict[str, Any] | None, str]:
    """gyro_sim's settings from its first status in the bag's diagnostics."""
    topic = topics.diagnostics
    if topic is None:
        return None, f"no {DIAGNOSTICS} topic"
    fallback: dict[str, Any] | None = None
    for step in reader.iter_batches([topic]):
        for batch in step.batches:
            for payload in _rows(batch.payloads):
                msg = _deserialize(payload, DIAGNOSTIC_ARRAY)
                for status in getattr(msg, "status", ()):
                    if not str(status.name).endswith(GYRO_STATUS_SUFFIX):
                        continue
                    values = values_from_diagnostics({kv.key: kv.value for kv in status.values})
                    if "vdc_sense" not in values or "mode_match" not in values:
                        continue
                    if _in_namespace(_node_of(status.name), topics.namespace):
                        return values, ""
                    fallback = fallback or values
    if fallback is not None:
        return fallback, ""
    return None, f"no gyro_sim status ('... {GYRO_STATUS_SUFFIX}') on {topic}"


def _parameter_value(value: Any) -> Any:
    t = int(value.type)
    if t == _BOOL:
        return bool(value.bool_value)
    if t == _INTEGER:
        return int(value.integer_value)
    if t == _DOUBLE:
        return float(value.double_value)
    if t == _STRING:
        return str(value.string_value)
    if t == _DOUBLE_ARRAY:
        return [float(v) for v in value.double_array_value]
    return None


def _is_gyro_node(node: str, namespace: str, declared: set[str]) -> bool:
    return node.endswith(_GYRO_NODE_NAME) or (
        _in_namespace(node, namespace) and bool(declared & _GYRO_ONLY)
    )


def _first_log_ns(reader: BagReader, topic: str) -> int | None:
    first: int | None = None
    for step in reader.iter_batches([topic]):
        for batch in step.batches:
            if len(batch):
                t = int(batch.log_time_ns[0])
                first = t if first is None else min(first, t)
        if first is not None:
            return first
    return first


def _from_parameter_events(
    reader: BagReader, topics: GyroTopics
) -> tuple[dict[str, Any] | None, str, list[str]]:
    """gyro_sim's settings at the first frequency sample, from its parameter events."""
    topic = topics.parameter_events
    if topic is None:
        return None, f"no {PARAMETER_EVENTS} topic", []
    known = {s.name for s in for_node(GYRO_SIM)}
    first_ns = _first_log_ns(reader, topics.frequencies)
    events: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    for step in reader.iter_batches([topic]):
        for batch in step.batches:
            for t, payload in zip(batch.log_time_ns.tolist(), _rows(batch.payloads), strict=True):
                msg = _deserialize(payload, PARAMETER_EVENT)
                if msg is None:
                    continue
                params = {}
                for p in [*msg.new_parameters, *msg.changed_parameters]:
                    value = _parameter_value(p.value)
                    if p.name in known and value is not None:
                        params[p.name] = value
                if params:
                    events.setdefault(str(msg.node), []).append((t, params))
    nodes = [
        n
        for n, ev in events.items()
        if _is_gyro_node(n, topics.namespace, {k for _, p in ev for k in p})
    ]
    preferred = topics.namespace + _GYRO_NODE_NAME
    node = preferred if preferred in nodes else (nodes[0] if len(nodes) == 1 else None)
    if node is None:
        many = f" (several: {sorted(nodes)}; choose with --topics)" if nodes else ""
        return None, f"no gyro_sim parameters on {topic}{many}", []
    limit = math.inf if first_ns is None else first_ns
    values: dict[str, Any] = {}
    later: set[str] = set()
    for t, params in sorted(events[node], key=lambda e: e[0]):
        if t <= limit:
            values.update(params)
        else:
            later.update(k for k, v in params.items() if values.get(k) != v)
    if not values:
        return None, f"no parameters of {node} on {topic} before the first frequency sample", []
    notes = []
    if later:
        notes.append(
            f"{node} changed {sorted(later)} during the bag; replayed at the parameters in force "
            "at the first frequency sample"
        )
    return values, "", notes


def _rows(payloads: Any) -> Iterable[bytes]:
    if hasattr(payloads, "ndim"):
        return (bytes(r) for r in payloads)
    return (bytes(p) for p in payloads)


__all__ = [
    "PARAMETER_EVENT",
    "PARAMETER_EVENTS",
    "SOURCES",
    "GyroTopics",
    "OperatingPointFlags",
    "ResolvedConfig",
    "find_gyro_topics",
    "resolve_config",
]
