"""The ``cberb`` command line: a thin adapter over the physics core (and the bag tools).

Every subcommand takes ``--json`` (one JSON object on stdout); those that read settings take
``--set NAME=VALUE`` (its help says which), SI units throughout. Bad input prints one line on
stderr and exits 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

import numpy as np

from . import __version__, ahrs_cli, budget_cli, demo, transient_cli
from .argtypes import (
    DEVICE_SET_HELP,
    add_set_option,
    finite_float,
    mode_count,
    output_directory,
    voltage,
    whirl_value,
)
from .bags import commands as bag_commands
from .model import (
    CberbError,
    DeviceParameters,
    OperatingPoint,
    ParameterError,
    all_coupled_frequencies_hz,
    check_stable,
    coupled_frequencies,
    exact_pull_in_voltage,
    instability_region,
    invert_rate,
    match_drive_voltage,
    match_sense_voltage,
    parse_overrides,
    split_slope_hz_per_rad_s,
    whirl_sign,
)

EXIT_USAGE = 2

Handler = Callable[[argparse.Namespace], dict[str, Any]]


class CliError(CberbError, ValueError):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def device_from(args: argparse.Namespace) -> DeviceParameters:
    """Table 1 with the ``--set`` overrides applied."""
    return DeviceParameters().with_overrides(parse_overrides(getattr(args, "set", None)))


# The physics subcommands' own default: the unbiased device, as the paper's Table 1 gives it.
# (budget and simulate default to the sensor's mode-matched point; their --help says so.)
AT_REST = (
    "Default operating point: 0 V drive and 0 V sense bias (the unbiased device of Table 1); "
    "give --vdc-drive/--vdc-sense for another."
)


def _bias_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vdc-drive", type=voltage, default=0.0, metavar="V", help="drive bias, V (0)")
    p.add_argument("--vdc-sense", type=voltage, default=0.0, metavar="V", help="sense bias, V (0)")


def _floats(values: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(values).ravel()]


# --- subcommands ---------------------------------------------------------------------------


def cmd_pull_in(args: argparse.Namespace) -> dict[str, Any]:
    device = device_from(args)
    op = OperatingPoint(device, n_modes=args.modes)
    return {
        "drive_v": op.drive.pull_in_v,
        "sense_v": op.sense.pull_in_v,
        "n_modes": args.modes,
        "drive_exact_v": exact_pull_in_voltage(device, "drive"),
        "sense_exact_v": exact_pull_in_voltage(device, "sense"),
    }


def cmd_modes(args: argparse.Namespace) -> dict[str, Any]:
    op = OperatingPoint(device_from(args), args.vdc_drive, args.vdc_sense, n_modes=args.modes)
    return {
        "drive_hz": _floats(op.uncoupled_frequencies_hz("drive")),
        "sense_hz": _floats(op.uncoupled_frequencies_hz("sense")),
        "vdc_drive": op.vdc_drive,
        "vdc_sense": op.vdc_sense,
        "n_modes": op.n_modes,
    }


def cmd_frequencies(args: argparse.Namespace) -> dict[str, Any]:
    op = OperatingPoint(device_from(args), args.vdc_drive, args.vdc_sense, n_modes=args.modes)
    omega = np.asarray(args.omega, dtype=float)
    check_stable(op, omega)
    if op.n_modes == 1:
        sweep = coupled_frequencies(op, omega)
        lower, upper = sweep.lower_hz, sweep.upper_hz
    else:
        freqs = all_coupled_frequencies_hz(op, omega)
        lower, upper = freqs[:, 0], freqs[:, 1]
    return {
        "omega_rad_s": _floats(omega),
        "lower_hz": _floats(lower),
        "upper_hz": _floats(upper),
        "split_hz": _floats(upper - lower),
        "whirl": [int(w) for w in whirl_sign(op, omega)],
        "vdc_drive": op.vdc_drive,
        "vdc_sense": op.vdc_sense,
        "n_modes": op.n_modes,
    }


def cmd_invert(args: argparse.Namespace) -> dict[str, Any]:
    op = OperatingPoint(device_from(args), args.vdc_drive, args.vdc_sense)
    rate = float(invert_rate(op, args.lower_hz, args.upper_hz, args.whirl))
    return {"omega_rad_s": rate, "vdc_drive": op.vdc_drive, "vdc_sense": op.vdc_sense}


def cmd_match(args: argparse.Namespace) -> dict[str, Any]:
    device = device_from(args)
    if (args.vdc_sense is None) == (args.vdc_drive is None):
        raise CliError("give exactly one of --vdc-sense V or --vdc-drive V")
    if args.vdc_sense is not None:
        vs = args.vdc_sense
        vd = match_drive_voltage(device, vs, args.modes)
    else:
        vd = args.vdc_drive
        vs = match_sense_voltage(device, vd, args.modes)
    op = OperatingPoint(device, vd, vs, n_modes=args.modes)
    zero = coupled_frequencies(op, 0.0)
    return {
        "vdc_drive": vd,
        "vdc_sense": vs,
        "split_hz": float(zero.split_hz),
        "frequency_hz": float(op.uncoupled_frequencies_hz("sense")[0]),
        "slope_hz_per_rad_s": float(split_slope_hz_per_rad_s(op, 1.0)),
    }


def cmd_figures(args: argparse.Namespace) -> dict[str, Any]:
    from .figures import write_figures

    written = write_figures(args.out, device_from(args), progress=not args.quiet)
    return {"out": str(args.out), "files": [str(p) for p in written]}


def cmd_reproduce(args: argparse.Namespace) -> dict[str, Any]:
    from .figures import reproduction_table

    return {"rows": reproduction_table(device_from(args))}


def cmd_stability(args: argparse.Namespace) -> dict[str, Any]:
    op = OperatingPoint(device_from(args), args.vdc_drive, args.vdc_sense)
    region = instability_region(op)
    return {
        "unstable_rad_s": [[lo, hi if math.isfinite(hi) else None] for lo, hi in region],
        "vdc_drive": op.vdc_drive,
        "vdc_sense": op.vdc_sense,
    }


# --- parser ---------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The full ``cberb`` parser: physics, bag and demo subcommands."""
    common = _Parser(add_help=False)
    common.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser = _Parser(
        prog="cberb",
        description="CBERB frequency-modulated MEMS gyroscope: physics, figures and bags.",
    )
    parser.add_argument("--version", action="version", version=f"cberb_ros {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("pull-in", parents=[common], help="static pull-in voltages")
    p.add_argument("--modes", type=mode_count, default=1, help="assumed modes per direction")
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_pull_in)

    p = sub.add_parser(
        "modes", parents=[common], help="uncoupled natural frequencies at rest", description=AT_REST
    )
    p.add_argument("--modes", type=mode_count, default=1, help="modes per direction (N)")
    _bias_options(p)
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_modes)

    p = sub.add_parser(
        "frequencies",
        parents=[common],
        help="coupled frequencies vs spin rate",
        description=AT_REST,
    )
    p.add_argument(
        "--omega",
        type=finite_float,
        nargs="+",
        required=True,
        metavar="W",
        help="spin rates, rad/s",
    )
    p.add_argument("--modes", type=mode_count, default=1, help="modes per direction")
    _bias_options(p)
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_frequencies)

    p = sub.add_parser(
        "invert", parents=[common], help="spin rate from the two frequencies", description=AT_REST
    )
    p.add_argument(
        "--lower-hz",
        type=finite_float,
        required=True,
        metavar="F",
        help="measured lower coupled frequency, Hz",
    )
    p.add_argument(
        "--upper-hz",
        type=finite_float,
        required=True,
        metavar="F",
        help="measured upper coupled frequency, Hz",
    )
    p.add_argument(
        "--whirl",
        type=whirl_value,
        default=1,
        metavar="1|-1",
        help="whirl sign of the lower mode as the simulator reports it",
    )
    _bias_options(p)
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_invert)

    p = sub.add_parser("match", parents=[common], help="bias that matches the two modes")
    p.add_argument("--vdc-sense", type=voltage, metavar="V", help="given sense bias, V")
    p.add_argument("--vdc-drive", type=voltage, metavar="V", help="given drive bias, V")
    p.add_argument("--modes", type=mode_count, default=1, help="modes per direction")
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_match)

    p = sub.add_parser(
        "stability",
        parents=[common],
        help="instability region of the spin rate",
        description=AT_REST,
    )
    _bias_options(p)
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_stability)

    p = sub.add_parser("figures", parents=[common], help="the paper's Figs. 2 to 7 (PNG + CSV)")
    p.add_argument(
        "--out",
        type=output_directory,
        required=True,
        metavar="DIR",
        help="output directory (created if absent)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_figures)

    p = sub.add_parser("reproduce", parents=[common], help="reproduction table against the paper")
    add_set_option(p, DEVICE_SET_HELP)
    p.set_defaults(handler=cmd_reproduce)

    ahrs_cli.register(sub, common)
    budget_cli.register(sub, common)
    bag_commands.register(sub, common)
    demo.register(sub, common)
    transient_cli.register(sub, common)
    return parser


def _print_human(result: dict[str, Any]) -> None:
    if "rows" in result:
        rows = result["rows"]
        widths = [
            max(len(str(r[k])) for r in rows + [dict.fromkeys(r, k) for r in rows[:1]])
            for k in rows[0]
        ]
        keys = list(rows[0])
        print("  ".join(k.ljust(w) for k, w in zip(keys, widths, strict=True)))
        for r in rows:
            print("  ".join(str(r[k]).ljust(w) for k, w in zip(keys, widths, strict=True)))
        return
    for key, value in result.items():
        print(f"{key}: {_human_value(key, value)}")


def _human_value(key: str, value: Any) -> str:
    """One value as a reader types it: numbers plain, mappings as NAME=VALUE, never a repr."""
    if isinstance(value, float) and (key.startswith("vdc_") or key.endswith("_v")):
        return repr(value)  # a voltage in full: typed back, it is the same float
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, Mapping):
        return ", ".join(f"{k}={_human_value(str(k), v)}" for k, v in value.items()) or "-"
    if isinstance(value, list | tuple) and value and isinstance(value[0], float):
        return " ".join(_human_value(key, v) for v in value)
    if isinstance(value, list | tuple):
        nested = any(isinstance(v, list | tuple | Mapping) for v in value)
        return ("; " if nested else " ").join(_human_value(key, v) for v in value) or "-"
    return str(value)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cberb``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.handler(args)
    except (CberbError, ValueError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"cberb {args.command}: error: {message}\n")
        return EXIT_USAGE
    except OSError as exc:
        # A path that the parser could not judge in advance (it changed, or a disk is full).
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(
            f"cberb {args.command}: error: {where}{exc.strerror or exc}; "
            "allowed: a path this user can write\n"
        )
        return EXIT_USAGE
    except ArithmeticError as exc:
        # Overflow or division by zero from extreme (but individually valid) parameters.
        sys.stderr.write(
            f"cberb {args.command}: error: these parameters leave the numerical range of the "
            f"model ({type(exc).__name__}); allowed: values closer to a MEMS device\n"
        )
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(f"cberb {args.command}: interrupted\n")
        return 130
    if result is None:
        return 0
    try:
        if args.json:
            json.dump(result, sys.stdout, allow_nan=False)
            sys.stdout.write("\n")
        else:
            _print_human(result)
        sys.stdout.flush()
    except BrokenPipeError:
        # A reader such as `head` closed the pipe: not an error of ours, and no traceback.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0


__all__ = ["build_parser", "main", "ParameterError"]


if __name__ == "__main__":
    raise SystemExit(main())
