"""``cberb budget``: the noise budget of an operating point, from physics (ROS-free)."""

from __future__ import annotations

import argparse
from typing import Any

from .argtypes import GYRO_SIM_SET_HELP, add_bias_options, add_set_option, finite_float
from .interfaces import AXES, THREE_AXES
from .sensor.budget import ACCELERATION_KEYS, DEFAULT_RATE_RAD_S, budget_of, cross_axis
from .sensor.settings import (
    operating_point_from,
    values_from_options,
)
from .sensor.three_axis import axes_setup

__all__ = ["cmd_budget", "register"]


def cmd_budget(args: argparse.Namespace) -> dict[str, Any]:
    """Each source's ARW, bias instability and rate random walk, and the totals."""
    values = values_from_options(
        vdc_drive=args.vdc_drive,
        vdc_sense=args.vdc_sense,
        mode_match=args.mode_match,
        assignments=args.set,
    )
    op = operating_point_from(values)
    b = budget_of(values, op=op, rate_rad_s=args.omega)
    out: dict[str, Any] = b.as_dict()
    out["vdc_drive_v"] = op.vdc_drive
    out["vdc_sense_v"] = op.vdc_sense
    out["mode_match"] = bool(values["mode_match"])
    if values["sensitive_axis"] == THREE_AXES:
        out["axes"] = _axes(values, args.omega)
    if not args.json:
        for key in ACCELERATION_KEYS:
            out[key] = " ".join(f"{axis}={_text(v)}" for axis, v in out[key].items())
        for a, row in out.pop("axes", {}).items():
            out[f"axis {a}"] = (
                f"vdc_drive={row['vdc_drive_v']:.6g} V "
                f"pull-in sense={row['pull_in_sense_v']:.5g} V "
                f"N={row['arw_rad_s_per_sqrt_hz']:.3g} rad/s/sqrt(Hz) "
                f"misalignment={', '.join(f'{m:.3g}' for m in row['misalignment_rad'])} rad "
                f"cross-axis={row['cross_axis_worst_rad_s_per_rad_s']:.3g} rad/s per rad/s"
            )
        terms = out.pop("terms")
        out.pop("sensitivities")
        shares = out.pop("shares_at_1s")
        for t in terms:
            out[f"term {t['name']}"] = (
                f"N={t['arw_rad_s_per_sqrt_hz']:.3g} rad/s/sqrt(Hz) "
                f"B={t['bias_instability_rad_s']:.3g} rad/s "
                f"K={t['rate_random_walk_rad_s_per_sqrt_s']:.3g} rad/s/sqrt(s) "
                f"({shares[t['name']]:.1%} at 1 s)"
            )
    return out


def _axes(values: dict[str, Any], omega: float) -> dict[str, Any]:
    """Per gyro of the three-axis unit: its point, its noise totals, its cross-axis error."""
    setup = axes_setup(values)
    cross = cross_axis(setup, omega)
    out: dict[str, Any] = {}
    for i, (a, op) in enumerate(zip(AXES, setup.ops, strict=True)):
        b = budget_of(values, op=op, rate_rad_s=omega)
        row = dict(cross[a])
        worst = row.pop("worst")
        out[a] = {
            "vdc_drive_v": op.vdc_drive,
            "vdc_sense_v": op.vdc_sense,
            "pull_in_drive_v": op.drive.pull_in_v,
            "pull_in_sense_v": op.sense.pull_in_v,
            "arw_rad_s_per_sqrt_hz": b.arw_rad_s_per_sqrt_hz,
            "bias_instability_rad_s": b.bias_instability_rad_s,
            "rate_random_walk_rad_s_per_sqrt_s": b.rate_random_walk_rad_s_per_sqrt_s,
            "grade": b.grade,
            "misalignment_rad": list(setup.angles_rad(i)),
            "cross_axis_rad_s_per_rad_s": row,
            "cross_axis_worst_rad_s_per_rad_s": worst,
        }
    return out


def _text(value: Any) -> str:
    """One acceleration entry in a text line: a number, a [+g, -g] pair, or n/a."""
    if value is None:
        return "n/a"
    if isinstance(value, list):
        return "/".join(f"{v:.4g}" for v in value)
    return f"{value:.4g}"


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``budget`` to the ``cberb`` parser."""
    p = sub.add_parser(
        "budget",
        parents=[common],
        help="noise budget from physics: ARW, bias instability, temperature coefficients",
        description=(
            "Predict each error source's angle random walk, bias instability and rate "
            "random walk at the operating point (IEEE Std 952 terms), and the temperature "
            "coefficients. --set takes every gyro_sim setting (see docs/nodes.md); with "
            "--set sensitive_axis=xyz each gyro of the three-axis unit is reported under "
            "'axes', with its cross-axis error. Default operating point: the sensor's "
            "mode-matched point, 5 V sense bias and the drive bias that matches it (12.21 V); "
            "--vdc-drive gives a mismatched one."
        ),
    )
    add_bias_options(
        p,
        drive_help="drive bias, V (mismatched; without it the drive bias is matched)",
        sense_help="sense bias, V (5)",
    )
    p.add_argument(
        "--omega",
        type=finite_float,
        default=DEFAULT_RATE_RAD_S,
        metavar="W",
        help=f"rate at which the budget holds, rad/s ({DEFAULT_RATE_RAD_S:g})",
    )
    add_set_option(p, GYRO_SIM_SET_HELP)
    p.set_defaults(handler=cmd_budget)
