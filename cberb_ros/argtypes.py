"""argparse value types shared by every ``cberb`` subcommand.

Each raises ``argparse.ArgumentTypeError`` with the bad text and the allowed range, which
the ``cberb`` parser prints as one line before exiting with code 2.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .model.errors import ParameterError
from .model.modes import MAX_MODES
from .sensor.settings import Setting

__all__ = [
    "finite_float",
    "int_range",
    "mode_count",
    "non_negative_float",
    "output_directory",
    "path_text",
    "positive_float",
    "add_bias_options",
    "add_set_option",
    "setting_value",
    "voltage",
    "whirl_value",
]


def finite_float(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite; allowed: a finite number")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def voltage(text: str) -> float:
    """A finite, non-negative bias voltage (pull-in is checked by the model)."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(
            f"{text!r} V is negative; allowed: 0 <= V < pull-in (give the magnitude)"
        )
    return value


def path_text(text: str) -> str:
    """A path as typed, not empty (an empty path would mean the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is empty; allowed: a path")
    return text


def output_directory(text: str) -> Path:
    """A directory to write into: absent (it is created) or an existing, writable directory.

    Checked before any work starts, so that a file in the way is one line, not a traceback
    after minutes of computing.
    """
    if not text:
        raise argparse.ArgumentTypeError("'' is empty; allowed: a directory path")
    path = Path(text)
    allowed = "allowed: a directory, or a path that can be created as one"
    probe = path
    while not probe.exists():
        if probe.is_symlink():  # a dangling link: mkdir would fail on it
            raise argparse.ArgumentTypeError(f"{text!r}: {probe} is a broken link; {allowed}")
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        where = "is a file" if probe == path else f"lies under the file {str(probe)!r}"
        raise argparse.ArgumentTypeError(f"{text!r} {where}; {allowed}")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: {probe} is not writable; {allowed}")
    return path


def mode_count(text: str) -> int:
    """Number of assumed modes per direction."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an integer; allowed: 1 to {MAX_MODES}"
        ) from None
    if not 1 <= value <= MAX_MODES:
        raise argparse.ArgumentTypeError(f"{value} modes; allowed: 1 to {MAX_MODES}")
    return value


def int_range(low: int, high: int) -> Callable[[str], int]:
    """An integer from ``low`` to ``high`` (argparse names the flag before the message)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not an integer; allowed: {low} to {high}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value}; allowed: {low} to {high}")
        return value

    parse.__name__ = "integer"
    return parse


def whirl_value(text: str) -> int:
    """Whirl sign, 1 or -1."""
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; allowed: 1 or -1") from None
    if number not in (1.0, -1.0):
        raise argparse.ArgumentTypeError(f"{text!r}; allowed: 1 or -1")
    return int(number)


def setting_value(setting: Setting, *, high: float | None = None) -> Callable[[str], Any]:
    """The argparse type of a setting's flag: its kind, then its range (``high`` overrides).

    The message quotes the text as typed, then the setting's own reason.
    """

    def parse(text: str) -> Any:
        if setting.kind == "double":
            value: Any = finite_float(text)
        elif setting.kind == "integer":
            try:
                value = int(text)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{text!r} is not an integer; allowed: {setting.bounds_text()}"
                ) from None
        else:
            value = text
        try:
            return setting.check(value, high=high)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None

    parse.__name__ = setting.name
    return parse


def add_bias_options(parser: argparse.ArgumentParser, *, drive_help: str, sense_help: str) -> None:
    """``--vdc-drive V``, ``--vdc-sense V`` and ``--mode-match``, one rule for every command.

    ``--vdc-drive`` chooses a mismatched point; without it the drive bias is matched
    (``cberb_ros.sensor.settings.values_from_options`` applies the rule).
    """
    parser.add_argument("--vdc-drive", type=voltage, metavar="V", help=drive_help)
    parser.add_argument("--vdc-sense", type=voltage, metavar="V", help=sense_help)
    parser.add_argument(
        "--mode-match",
        action="store_true",
        help="match the drive frequency to the sense frequency at --vdc-sense",
    )


DEVICE_SET_HELP = (
    "override a device parameter of Table 1 (SI; repeatable), e.g. youngs_modulus=169e9; "
    "names: the DeviceParameters fields (beam_length ... permittivity)"
)
GYRO_SIM_SET_HELP = (
    "set any gyro_sim setting (repeatable; names and ranges in docs/nodes.md), "
    "e.g. white_noise_hz_per_sqrt_hz=0.01 or youngs_modulus=169e9"
)


def add_set_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--set NAME=VALUE`` (repeatable), with what this command's ``--set`` takes.

    Only commands that read settings offer it: elsewhere argparse refuses it as an
    unrecognised argument rather than the command ignoring it.
    """
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=help_text)
