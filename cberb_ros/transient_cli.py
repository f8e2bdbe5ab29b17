"""``cberb transient``: the device integrated in time with its loops, read as the nodes do.

Registered by ``cberb_ros.cli`` through :func:`register`. Bad input raises a ``CberbError``
or ``ValueError``, which the CLI prints as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from .argtypes import add_set_option, finite_float, int_range, positive_float, voltage
from .model import DeviceParameters, OperatingPoint, ParameterError, mode_matched_point
from .model.averaging import amplitude_detuning
from .model.parameters import parse_overrides
from .model.sensitivity import check_amplitude
from .model.transient import (
    DEFAULT_AMPLITUDE_M,
    LoopSettings,
    RateProfile,
    amplitude_sweep,
    simulate,
)

__all__ = ["register", "cmd_transient"]

MAX_POINTS = 10_000
SWEEP_STEP_M = 0.025e-6  # the amplitude sweep's grid: 0.025 um steps up to 0.4 um
SWEEP_MAX_M = 0.4e-6
SWEEP_DURATION_S = 0.15  # per amplitude; the first 0.05 s (lock-in) is not read
_EXTRA = ("quality_factor", "tracker_bandwidth_hz", "temperature_k")
# RK4 on an oscillator is stable from about 2.2 steps a period; the top keeps a run finite.
STEPS_PER_PERIOD_RANGE = (4, 100_000)


def _split_sets(items: list[str]) -> tuple[list[str], dict[str, float]]:
    """Device overrides for ``parse_overrides`` and the transient's own NAME=VALUE."""
    device, extra = [], {}
    for item in items:
        name, sep, text = item.partition("=")
        if sep and name.strip() in _EXTRA:
            try:
                value = float(text)
            except ValueError:
                raise ParameterError(f"{name.strip()}={text!r} is not a number") from None
            if not (math.isfinite(value) or name.strip() == "quality_factor") or value <= 0:
                raise ParameterError(f"{name.strip()}={value!r}; allowed: a value > 0")
            extra[name.strip()] = value
        else:
            device.append(item)
    return device, extra


def _profile(args: argparse.Namespace) -> RateProfile:
    if (args.omega is None) == (args.omega_profile is None):
        raise ParameterError("give exactly one of --omega W or --omega-profile step|sine")
    if args.omega is not None:
        return RateProfile("constant", args.omega)
    if args.omega_profile == "step":
        return RateProfile("step", args.offset, args.amplitude, t0_s=args.duration / 4, rise_s=1e-4)
    return RateProfile("sine", args.offset, args.amplitude, period_s=args.period)


def _decimate(values: np.ndarray, every: int) -> list[float]:
    return [float(v) for v in np.asarray(values)[::every]]


def _progress_bar(args: argparse.Namespace) -> Any:
    if args.quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=100, unit="%", desc="cberb transient", file=sys.stderr, leave=False)


@contextmanager
def _progress(args: argparse.Namespace) -> Iterator[Callable[[float], None]]:
    """A progress callback (fraction done) on the bar, closed when the block ends."""
    bar = _progress_bar(args)

    def progress(fraction: float) -> None:
        if bar is not None:
            bar.n = round(100 * fraction)
            bar.refresh()

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()


def _sweep_grid(op: OperatingPoint) -> np.ndarray:
    """0.025 um steps to 0.4 um, short of where ``check_amplitude`` refuses either mode."""
    limit = min(op.device.gap / 3.0 - dm.deflection_m for dm in (op.sense, op.drive))
    grid = SWEEP_STEP_M * np.arange(1, round(SWEEP_MAX_M / SWEEP_STEP_M) + 1)
    grid = grid[grid < 0.9 * limit]
    if grid.size == 0:
        raise ParameterError(f"the static deflection leaves no amplitude to sweep (< {limit:g} m)")
    return grid


def _cmd_amplitude_sweep(
    args: argparse.Namespace, op: OperatingPoint, loops: LoopSettings
) -> dict[str, Any]:
    """``--plot-amplitude``: rest frequency shifts against amplitude, in time and averaging."""
    given = [n for n in ("omega", "omega_profile", "plot") if getattr(args, n) is not None]
    if args.thermal:
        given.append("thermal")
    if given:
        flags = ", ".join("--" + g.replace("_", "-") for g in given)
        raise ParameterError(f"--plot-amplitude sweeps the amplitude at rest; drop {flags}")
    grid = _sweep_grid(op)
    with _progress(args) as progress:
        sweep = amplitude_sweep(
            op, grid, duration_s=args.duration or SWEEP_DURATION_S,
            steps_per_period=args.steps_per_period, progress=progress,
        )  # fmt: skip
    from .transient_plot import plot_amplitude_sweep

    title = (
        f"rest frequency shift, vdc_drive {op.vdc_drive:.4g} V, vdc_sense {op.vdc_sense:.4g} V "
        f"(cberb transient --plot-amplitude)"
    )
    plot_amplitude_sweep(sweep, args.plot_amplitude, title=title)
    det = amplitude_detuning(op, loops.amplitude_sense_m, loops.amplitude_drive_m)
    return {
        "amplitude_m": [float(a) for a in sweep.amplitude_m],
        "sense_shift_hz": [float(v) for v in sweep.sense_shift_hz],
        "drive_shift_hz": [float(v) for v in sweep.drive_shift_hz],
        "sense_shift_averaging_hz": [float(v) for v in sweep.sense_averaging_hz],
        "drive_shift_averaging_hz": [float(v) for v in sweep.drive_averaging_hz],
        "detuning_hz": [float(v) for v in sweep.drive_shift_hz - sweep.sense_shift_hz],
        "split_hz": [float(v) for v in sweep.split_hz],
        "detuning_averaging_hz": [
            float(v) for v in sweep.drive_averaging_hz - sweep.sense_averaging_hz
        ],
        # Averaging at the loops' amplitudes (--amplitude-sense-m, --amplitude-drive-m).
        "operating_amplitude_sense_m": loops.amplitude_sense_m,
        "operating_amplitude_drive_m": loops.amplitude_drive_m,
        "operating_detuning_hz": det.detuning_hz,
        "operating_split_hz": det.split_hz,
        "drive_bias_change_v": det.drive_bias_change_v,
        "wall_s": sweep.wall_s,
        "plot": str(args.plot_amplitude),
        "vdc_drive": op.vdc_drive,
        "vdc_sense": op.vdc_sense,
    }


def summary(out: dict[str, Any]) -> dict[str, Any]:
    """Key lines of a run for a reader: first and last values, the estimate's error.

    The sample arrays go to ``--json`` (and ``--plot``), never to the terminal.
    """
    t = np.asarray(out["time_s"], dtype=float)
    lines: dict[str, Any] = {"samples": f"{t.size} (the arrays: --json, or --plot FILE.png)"}
    if t.size == 0:
        return lines | {k: out[k] for k in ("steps", "wall_s", "vdc_drive", "vdc_sense")}
    lines["time_s"] = f"{t[0]:.6g} to {t[-1]:.6g}"
    for key, fmt in (
        ("lower_hz", ".10g"),
        ("upper_hz", ".10g"),
        ("rate_applied_rad_s", ".6g"),
        ("rate_estimate_rad_s", ".6g"),
    ):
        v = np.asarray(out[key], dtype=float)
        lines[key] = f"{v[0]:{fmt}} at the start, {v[-1]:{fmt}} at the end"
    error = np.asarray(out["rate_estimate_rad_s"], float) - np.asarray(
        out["rate_applied_rad_s"], float
    )
    tail = error[error.size * 3 // 4 :]
    tail = tail[np.isfinite(tail)]
    lines["estimate error, last quarter"] = (
        f"rms {math.sqrt(float(np.mean(tail**2))):.3g} rad/s, "
        f"max {float(np.max(np.abs(tail))):.3g} rad/s"
        if tail.size
        else "n/a (no finite estimate)"
    )
    for key in ("steps", "wall_s", "pattern", "vdc_drive", "vdc_sense"):
        lines[key] = out[key]
    return lines


def cmd_transient(args: argparse.Namespace) -> dict[str, Any]:
    items, extra = _split_sets(list(args.set))
    device = DeviceParameters().with_overrides(parse_overrides(items))
    q = extra.get("quality_factor", 1e4)
    if args.mode_match:
        if args.vdc_drive is not None:
            raise ParameterError("--mode-match chooses the drive bias; do not give --vdc-drive")
        op = mode_matched_point(
            device, vdc_sense=args.vdc_sense if args.vdc_sense is not None else 5.0,
            quality_factor=q,
        )  # fmt: skip
    else:
        op = OperatingPoint(
            device,
            args.vdc_drive if args.vdc_drive is not None else 10.0,
            args.vdc_sense if args.vdc_sense is not None else 5.0,
            quality_factor=q,
        )
    loops = LoopSettings(
        tracker_bandwidth_hz=extra.get("tracker_bandwidth_hz", 50.0),
        amplitude_sense_m=args.amplitude_sense_m,
        amplitude_drive_m=args.amplitude_drive_m,
    )
    # Refuse bad amplitudes before the progress bar starts, so the error is one line.
    check_amplitude(op, "sense", loops.amplitude_sense_m)
    check_amplitude(op, "drive", loops.amplitude_drive_m)
    if args.plot_amplitude:
        return _cmd_amplitude_sweep(args, op, loops)
    if args.duration is None:
        raise ParameterError("give --duration S (the simulated time)")
    profile = _profile(args)
    with _progress(args) as progress:
        res = simulate(
            op, profile, args.duration, loops=loops, steps_per_period=args.steps_per_period,
            temperature_k=extra.get("temperature_k", 300.0), thermal=args.thermal,
            seed=args.seed, progress=progress,
        )  # fmt: skip
    if args.plot:
        from .transient_plot import plot_transient

        plot_transient(res, args.plot, tracker_bandwidth_hz=loops.tracker_bandwidth_hz)
    every = max(1, math.ceil(res.time_s.size / MAX_POINTS))
    out = {
        "time_s": _decimate(res.time_s, every),
        "lower_hz": _decimate(res.lower_hz, every),
        "upper_hz": _decimate(res.upper_hz, every),
        "rate_estimate_rad_s": _decimate(res.rate_estimate_rad_s, every),
        "quasi_static_lower_hz": _decimate(res.quasi_static_lower_hz, every),
        "quasi_static_upper_hz": _decimate(res.quasi_static_upper_hz, every),
        "rate_applied_rad_s": _decimate(res.rate_applied_rad_s, every),
        "steps": res.steps,
        "wall_s": res.wall_s,
        "pattern": res.pattern,
        "vdc_drive": op.vdc_drive,
        "vdc_sense": op.vdc_sense,
    }
    return out if args.json else summary(out)


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add ``cberb transient`` to the ``cberb`` parser."""
    p = sub.add_parser(
        "transient", parents=[common], help="the resonator in time with its PLL + AGC loops"
    )
    p.add_argument("--omega", type=finite_float, metavar="W", help="constant rate, rad/s")
    p.add_argument("--omega-profile", choices=("step", "sine"), help="rate profile")
    p.add_argument("--amplitude", type=finite_float, default=10.0, metavar="A",
                   help="step size or sine amplitude of the profile, rad/s")  # fmt: skip
    p.add_argument("--offset", type=finite_float, default=100.0, metavar="W",
                   help="rate before the step / the sine's mean, rad/s")  # fmt: skip
    p.add_argument("--period", type=positive_float, default=0.05, metavar="S",
                   help="sine period, s")  # fmt: skip
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="simulated time, s (with --plot-amplitude: per amplitude, "
                        f"default {SWEEP_DURATION_S:g})")  # fmt: skip
    p.add_argument("--vdc-drive", type=voltage, metavar="V", help="drive bias, V (default 10)")
    p.add_argument("--vdc-sense", type=voltage, metavar="V", help="sense bias, V (default 5)")
    p.add_argument("--mode-match", action="store_true", help="tune the drive bias onto sense")
    p.add_argument("--amplitude-drive-m", type=positive_float, default=DEFAULT_AMPLITUDE_M,
                   metavar="M", help="drive loop CoM amplitude, m")  # fmt: skip
    p.add_argument("--amplitude-sense-m", type=positive_float, default=DEFAULT_AMPLITUDE_M,
                   metavar="M", help="sense loop CoM amplitude, m")  # fmt: skip
    p.add_argument("--steps-per-period", type=int_range(*STEPS_PER_PERIOD_RANGE), default=100,
                   metavar="N", help="RK4 steps per carrier period, "
                   f"{STEPS_PER_PERIOD_RANGE[0]} to {STEPS_PER_PERIOD_RANGE[1]} "
                   "(100; 400: converged to 1e-9)")  # fmt: skip
    p.add_argument("--thermal", action="store_true", help="add the thermal force")
    p.add_argument("--seed", type=int, default=0, help="seed of the thermal force")
    p.add_argument("--plot", metavar="FILE.png", help="write a PNG of the readout")
    p.add_argument("--plot-amplitude", metavar="FILE.png",
                   help="instead of a run: sweep the carrier amplitude at rest (both modes, "
                        "0.025 to 0.4 um) and plot the frequency shifts against first-order "
                        "averaging")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set_option(p, "override a device parameter of Table 1 (SI), or quality_factor, "
                   "tracker_bandwidth_hz, temperature_k (repeatable)")  # fmt: skip
    p.set_defaults(handler=cmd_transient)
