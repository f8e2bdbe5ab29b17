"""Parameter names a node does not have: warned at start-up, refused naming them when live.

ROS lets one params file carry the parameters of several nodes (``/**:`` applies to every
node), so a start-up override of a name the node lacks is not an error: the node warns,
naming it and the nearest names it has, and runs. A live set of such a name is refused
with a reason that names it; rclpy's own refusal lists no name (a generator is consumed
before the list of names is made).
"""

from __future__ import annotations

import difflib
from collections.abc import Collection, Iterable
from typing import Any

from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = [
    "UndeclaredParameterError",
    "foreign_overrides",
    "refuse_undeclared",
    "warn_foreign_overrides",
]

# Parameters rclpy itself declares or may declare on every node.
_RCLPY_NAMES = frozenset({"use_sim_time", "start_type_description_service"})
_RCLPY_PREFIXES = ("qos_overrides.",)


class UndeclaredParameterError(ParameterNotDeclaredException):
    """A set of names the node does not have; the message names them and the nearest.

    A ParameterNotDeclaredException, so rclpy's parameter service turns it into the
    refusal's reason and callers that catch rclpy's exception still do.
    """

    def __init__(self, node: str, names: list[str], known: Collection[str]) -> None:
        Exception.__init__(self, _text(node, names, known, "not set"))
        self.names = names


def _text(node: str, names: list[str], known: Collection[str], outcome: str) -> str:
    parts = []
    for name in names:
        near = difflib.get_close_matches(name, list(known), n=2)
        hint = f" (did you mean {' or '.join(near)}?)" if near else ""
        parts.append(f"{name}{hint}")
    return (
        f"{node} has no parameter {', '.join(parts)}; {outcome}; allowed: the names "
        f"`ros2 param list {node}` shows"
    )


def _ours(name: str) -> bool:
    return name in _RCLPY_NAMES or name.startswith(_RCLPY_PREFIXES)


def foreign_overrides(node: Node, known: Collection[str]) -> list[str]:
    """Start-up overrides (``-p``, params file) naming no parameter of ``node``, sorted."""
    overrides: dict[str, Any] = getattr(node, "_parameter_overrides", {})
    return sorted(n for n in overrides if n not in known and not _ours(n))


def warn_foreign_overrides(node: Node, known: Collection[str]) -> None:
    """Log one warning naming the start-up overrides this node has no parameter for."""
    names = foreign_overrides(node, known)
    if names:
        node.get_logger().warning(
            _text(
                node.get_name(),
                names,
                known,
                "ignored (a shared params file may carry "
                "other nodes' parameters, so this is a warning, not a refusal)",
            )
        )


def refuse_undeclared(node: Node, params: Iterable[Parameter[Any]]) -> None:
    """Raise UndeclaredParameterError for a set naming parameters ``node`` lacks."""
    if getattr(node, "_allow_undeclared_parameters", False):
        return
    declared = node._parameters  # rclpy keeps its declared names here
    missing = [p.name for p in params if p.name not in declared]
    if missing:
        raise UndeclaredParameterError(node.get_name(), missing, list(declared))
