"""``cberb budget``: the noise budget of an operating point, from physics (ROS-free)."""

from __future__ import annotations

import argparse
from typing import Any

from .argtypes import add_bias_options, finite_float
from .sensor.budget import ACCELERATION_KEYS, DEFAULT_RATE_RAD_S, budget
from .sensor.settings import (
    noise_from,
    operating_point_from,
    temperature_from,
    thermal_from,
    values_from_options,
)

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
    b = budget(
        op,
        noise_from(values),
        thermal=thermal_from(values),
        temperature=temperature_from(values),
        rate_rad_s=args.omega,
    )
    out: dict[str, Any] = b.as_dict()
    out["vdc_drive_v"] = op.vdc_drive
    out["vdc_sense_v"] = op.vdc_sense
    out["mode_match"] = bool(values["mode_match"])
    if not args.json:
        for key in ACCELERATION_KEYS:
            out[key] = " ".join(f"{axis}={_text(v)}" for axis, v in out[key].items())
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
            "coefficients. --set takes every gyro_sim setting (see docs/nodes.md)."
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
    p.set_defaults(handler=cmd_budget)
