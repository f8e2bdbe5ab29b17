"""``cberb ahrs``: the robot-stack consumer, run live; heading and attitude errors side by side.

A truth node (the ideal IMU of a scripted trajectory) feeds each chain's gyro (the CBERB
gyro_sim, three axes, and a gz-sensors Gaussian IMU of the same white noise); the Fusion
AHRS consumes each gyro's ``imu/data_raw`` with SensorDataQoS and the truth's
accelerometer. The errors against the truth are summed up per chain, beside what each
gyro's noise predicts (``cberb_ros.robot.comparison``). The nodes run in this process
(``cberb_ros.nodes.robot_chain``).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING, Any

from .argtypes import GYRO_SIM_SET_HELP, add_set_option, positive_float
from .model.errors import ParameterError
from .sensor.settings import parse_assignments

if TYPE_CHECKING:  # the robot stack (scipy.signal, scipy.stats) loads when `ahrs` runs
    from .robot.comparison import Comparison
    from .robot.gaussian_imu import GaussianGyroNoise

__all__ = ["cmd_ahrs", "print_comparison", "register"]

_GAUSSIAN_NAMES = (
    "stddev",
    "bias_mean",
    "bias_stddev",
    "dynamic_bias_stddev",
    "dynamic_bias_correlation_time",
)


def _gaussian(items: list[str], rate_hz: float, values: dict[str, Any]) -> GaussianGyroNoise:
    """The Gaussian gyro: the matched default with ``--gaussian NAME=VALUE`` overrides."""
    from .robot.baseline import matched_gaussian_noise
    from .robot.settings import GAUSSIAN_IMU_NODE, gaussian_noise_from, robot_for_node

    base = matched_gaussian_noise(rate_hz, values)
    if not items:
        return base
    specs = {s.name: s for s in robot_for_node(GAUSSIAN_IMU_NODE) if s.name in _GAUSSIAN_NAMES}
    current: dict[str, Any] = {
        "stddev": base.stddev_rad_s,
        "bias_mean": base.bias_mean_rad_s,
        "bias_stddev": base.bias_stddev_rad_s,
        "dynamic_bias_stddev": base.dynamic_bias_stddev_rad_s_per_sqrt_s,
        "dynamic_bias_correlation_time": base.dynamic_bias_correlation_time_s,
    }
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in specs:
            raise ParameterError(
                f"--gaussian {item!r}; allowed: NAME=VALUE with NAME one of {', '.join(specs)}"
            )
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"--gaussian {item!r}: {text!r} is not a number") from None
        current[name] = specs[name].check(value)
    return gaussian_noise_from(current)


def _chains(text: str) -> tuple[str, ...]:
    from .nodes.robot_chain import CHAINS

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in CHAINS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}; allowed: a comma-separated list of {', '.join(CHAINS)}"
        )
    return names


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):.4g}"


def cmd_ahrs(args: argparse.Namespace) -> dict[str, Any]:
    """Run the chains live and compare their attitude errors."""
    from .nodes.robot_chain import ChainOptions, run_chains

    values = parse_assignments(args.set)
    options = ChainOptions(
        duration_s=args.duration_s,
        rate_hz=args.rate_hz,
        gain=args.gain,
        chains=args.chains,
        seed=args.seed,
        gaussian=_gaussian(args.gaussian, args.rate_hz, values),
        gyro_sim=values,
    )
    quiet = args.json or args.quiet
    comparison = run_chains(
        options, progress=None if quiet else lambda text: print(text, file=sys.stderr)
    )
    out = comparison.as_dict()
    if args.plot:
        from .ahrs_plot import plot_comparison

        out["plot"] = str(plot_comparison(comparison, args.plot))
    if args.json:
        return out
    print(
        f"{args.duration_s:g} s trajectory at {args.rate_hz:g} Hz, Fusion AHRS gain {args.gain:g}"
    )
    print_comparison(comparison)
    if args.plot:
        print(f"plot: {out['plot']}")
    return {}


_SUMMARY_KEYS = (
    "heading_rms_rad",
    "heading_final_rad",
    "heading_max_abs_rad",
    "tilt_rms_rad",
    "tilt_final_rad",
    "tilt_max_rad",
    "attitude_rms_rad",
    "attitude_final_rad",
)


def print_comparison(comparison: Comparison) -> None:
    """The chains side by side, in degrees: measured errors, then the noise's predictions."""
    results = comparison.results
    names = list(results)
    rows = [["metric (deg)", *(results[n].label for n in names)]]
    for key in _SUMMARY_KEYS:
        rows.append(
            [key.removesuffix("_rad"), *(_deg(getattr(results[n].summary, key)) for n in names)]
        )
    for key in sorted({k for n in names for k in results[n].predicted}):
        cells = [
            _deg(results[n].predicted[key]) if key in results[n].predicted else "-" for n in names
        ]
        rows.append([f"predicted {key.removesuffix('_rad')}", *cells])
    for key, label in (
        ("static_mean_rad_s", "gyro error at rest x y z (deg/s)"),
        ("mean_rad_s", "gyro error mean x y z (deg/s)"),
        ("std_rad_s", "gyro error std x y z (deg/s)"),
    ):
        cells = [
            " ".join(f"{math.degrees(v):+.2g}" for v in results[n].gyro_error[key])
            if key in results[n].gyro_error
            else "-"
            for n in names
        ]
        rows.append([label, *cells])
    if any("predicted_rest_error_rad_s" in results[n].record.gyro for n in names):
        cells = [
            " ".join(f"{math.degrees(v):.2g}" for v in results[n].record.gyro[key])
            if (key := "predicted_rest_error_rad_s") in results[n].record.gyro
            else "-"
            for n in names
        ]
        rows.append(["predicted |gyro error| at rest (deg/s)", *cells])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    for name, rec in comparison.missing.items():
        print(f"{name}: not run ({rec.reason})")


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``ahrs`` to the ``cberb`` parser."""
    p = sub.add_parser(
        "ahrs",
        parents=[common],
        help="robot-stack consumer: an AHRS fed by gyro_sim and by a Gaussian IMU, live",
        description=(
            "Run truth_imu -> gyro_sim (three axes) -> ahrs_filter and truth_imu -> "
            "gaussian_imu -> ahrs_filter as real nodes in this process, then report each "
            "chain's heading, tilt and attitude error against the truth. --set takes gyro_sim "
            "settings (see docs/nodes.md)."
        ),
    )
    p.add_argument(
        "--duration-s",
        type=positive_float,
        default=60.0,
        metavar="S",
        help="length of the trajectory, s (60)",
    )
    p.add_argument(
        "--rate-hz",
        type=positive_float,
        default=100.0,
        metavar="HZ",
        help="truth and gyro rate, Hz (100: every chain shares one executor)",
    )
    p.add_argument(
        "--gain",
        type=positive_float,
        default=0.5,
        metavar="K",
        help="the AHRS's accelerometer gain, 1/s (0.5, Fusion's default)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of both gyros' noise (0)")
    p.add_argument(
        "--chains",
        type=_chains,
        default=("cberb", "gaussian", "ideal"),
        metavar="LIST",
        help="chains to run, of cberb,cberb_no_g,gaussian,ideal (cberb,gaussian,ideal)",
    )
    p.add_argument(
        "--gaussian",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="Gaussian IMU override: stddev, bias_mean, bias_stddev, "
        "dynamic_bias_stddev, dynamic_bias_correlation_time (SI)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="write the errors against time")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_set_option(
        p, GYRO_SIM_SET_HELP.replace("gyro_sim setting", "setting of the chain's gyro_sim")
    )
    p.set_defaults(handler=cmd_ahrs)
