"""Console-script start-up that stays clean when Ctrl-C or SIGTERM comes early.

Importing the node pulls in rclpy, numpy and scipy, which takes about a second (several
seconds on a loaded machine). Until rclpy installs its own handlers, a signal would print an
import traceback or kill the process with the default SIGTERM action. So the console-script
modules import nothing heavy: ``launch`` installs handlers first, then imports the node.
Once rclpy is initialised (``quiet``), the handlers stay in rclpy's chain but only
record the request: rclpy shuts the context down and the executor returns. Raising
KeyboardInterrupt at that stage could land inside rclpy's C++ callbacks.

``cberb play`` and ``cberb record`` run their own loop on a context without rclpy's
handlers; :func:`stop_signals` gives them handlers that only note which signal came, so
the loop ends cleanly and the bag is finished.
"""

from __future__ import annotations

import importlib
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType
from typing import Any

__all__ = ["StopSignal", "launch", "quiet", "stop_requested", "stop_signals"]

_stop = False
_raise = True


def _handler(signum: int, frame: FrameType | None) -> None:
    global _stop
    _stop = True
    if _raise:
        raise KeyboardInterrupt


def quiet() -> None:
    """From now on a signal only records the stop request (rclpy handles the shutdown)."""
    global _raise
    _raise = False


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM has arrived (even if its KeyboardInterrupt was swallowed)."""
    return _stop


def launch(module: str, factory: str, args: list[str] | None, prog: str) -> int:
    """Run ``module.factory`` as a node: 0 on Ctrl-C / SIGTERM, 2 on a refused start-up value."""
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    try:
        node_module = importlib.import_module(module)
        from ._common import run

        if _stop:
            return 0
        return run(getattr(node_module, factory), args, prog)
    except KeyboardInterrupt:
        return 0


def node_entry(
    module: str, name: str, prog: str
) -> tuple[Callable[..., int], Callable[[str], Any]]:
    """A console script's ``main(args=None)`` and its module's lazy ``__getattr__``."""

    def main(args: list[str] | None = None) -> int:
        return launch(module, name, args, prog)

    main.__doc__ = f"Console script ``{prog}``."
    return main, lazy_export(module, name)


def lazy_export(module: str, name: str) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``module.name`` on first use only.

    The console-script modules stay light (rclpy loads after the signal handlers are in
    place) while ``from cberb_ros.nodes.gyro_sim import GyroSimNode`` still works.
    """

    def __getattr__(attr: str) -> Any:
        if attr == name:
            return getattr(importlib.import_module(module), name)
        raise AttributeError(f"module has no attribute {attr!r}")

    return __getattr__


@dataclass
class StopSignal:
    """The stop request :func:`stop_signals` records: the latest signal's name, or None."""

    name: str | None = None


@contextmanager
def stop_signals() -> Iterator[StopSignal]:
    """Inside, SIGINT and SIGTERM only set ``name``; the previous handlers return on exit."""
    stop = StopSignal()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.name = signal.Signals(signum).name

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
