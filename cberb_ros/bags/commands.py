"""``cberb`` subcommands of the bag layer: simulate, replay, record, play, bag-repair.

Registered by ``cberb_ros.cli`` through :func:`register`. ``simulate``, ``replay`` and
``bag-repair`` are ROS-free; ``record`` and ``play`` need rclpy (``cberb_ros.nodes``), loaded
only when they run. Handlers return a dict (printed as JSON with ``--json``); bad input
raises a ``CberbError``/``ValueError``, which the CLI prints as one line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cberb_ros.argtypes import finite_float, non_negative_float, positive_float, voltage
from cberb_ros.bags.config import GYRO_TOPICS, GyroConfig, command_line
from cberb_ros.bags.errors import BagError
from cberb_ros.model.parameters import DeviceParameters, parse_overrides
from cberb_ros.sensor.noise import NoiseSettings
from cberb_ros.sensor.profiles import RateProfile

SIMULATE_PROFILES = ("constant", "step", "sine", "ramp")


class BagCommandError(BagError):
    """Bad options of a bag subcommand."""


# --- argparse types ---------------------------------------------------------------------


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an integer; allowed: 0 to 2**31-1"
        ) from None
    if not 0 <= value <= 2**31 - 1:
        raise argparse.ArgumentTypeError(f"{value}; allowed: 0 to 2**31-1")
    return value


def _rate_hz(text: str) -> float:
    value = positive_float(text)
    if value > 1e6:
        raise argparse.ArgumentTypeError(f"{text!r} Hz; allowed: > 0 and <= 1e6 Hz")
    return value


# --- simulate ---------------------------------------------------------------------------


def simulate_command_line(args: argparse.Namespace) -> str:
    """The canonical ``cberb simulate`` command line of parsed options (every option given)."""
    argv = ["cberb", "simulate", "--profile", args.profile]
    for flag, value in (
        ("--amplitude", args.amplitude),
        ("--period", args.period),
        ("--offset", args.offset),
        ("--duration", args.duration),
        ("--rate", args.rate),
        ("--seed", args.seed),
    ):
        argv += [flag, repr(value)]
    if args.vdc_drive is not None:
        argv += ["--vdc-drive", repr(args.vdc_drive)]
    else:
        argv.append("--mode-match")
    if args.vdc_sense is not None:
        argv += ["--vdc-sense", repr(args.vdc_sense)]
    argv += ["--quality-factor", repr(args.quality_factor)]
    if args.noise:
        argv += [
            "--white-noise",
            repr(args.white_noise),
            "--drift",
            repr(args.drift),
            "--tracker-bandwidth",
            repr(args.tracker_bandwidth),
        ]
    else:
        argv.append("--no-noise")
    argv += ["--sensitive-axis", args.sensitive_axis, "--frame-id", args.frame_id]
    for item in args.set:
        argv += ["--set", item]
    if args.start_ns is not None:
        argv += ["--start-ns", str(args.start_ns)]
    argv += ["--output", str(args.output)]
    return command_line(argv)


def config_from_args(args: argparse.Namespace) -> GyroConfig:
    """The simulation configuration of ``cberb simulate`` options."""
    if args.mode_match and args.vdc_drive is not None:
        msg = (
            f"--mode-match chooses the drive bias; --vdc-drive {args.vdc_drive:g} V cannot be "
            "given with it (give --vdc-drive V --vdc-sense V, or --mode-match [--vdc-sense V])"
        )
        raise BagCommandError(msg)
    defaults = GyroConfig()
    mode_match = args.vdc_drive is None
    device = DeviceParameters().with_overrides(parse_overrides(args.set))
    noise = NoiseSettings(
        enabled=args.noise,
        white_noise_hz_per_sqrt_hz=args.white_noise,
        drift_hz_per_sqrt_s=args.drift,
        tracker_bandwidth_hz=args.tracker_bandwidth,
    )
    profile = RateProfile(
        kind=args.profile,
        amplitude_rad_s=args.amplitude,
        period_s=args.period,
        offset_rad_s=args.offset,
    )
    return GyroConfig(
        device=device,
        mode_match=mode_match,
        vdc_sense=defaults.vdc_sense if args.vdc_sense is None else args.vdc_sense,
        vdc_drive=defaults.vdc_drive if args.vdc_drive is None else args.vdc_drive,
        quality_factor=args.quality_factor,
        noise=noise,
        publish_rate=args.rate,
        seed=args.seed,
        sensitive_axis=args.sensitive_axis,
        frame_id=args.frame_id,
        profile=profile,
        source="simulate",
        command=simulate_command_line(args),
    )


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.config import operating_point_summary
    from cberb_ros.bags.simulate import sample_count, simulate_bag

    config = config_from_args(args)
    op = config.operating_point()
    out = Path(args.output)
    if out.exists():
        msg = f"{out}: exists already; simulate writes a new bag directory"
        raise BagCommandError(msg)
    n = sample_count(args.duration, config.publish_rate)
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=n,
            unit="sample",
            unit_scale=True,
            desc="cberb simulate",
            file=sys.stderr,
            leave=False,
        )
    try:
        result = simulate_bag(
            out,
            config,
            duration_s=args.duration,
            start_ns=args.start_ns,
            progress=bar.update if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()
    if not args.quiet:
        sys.stderr.write(
            f"cberb simulate: {out}: {result.message_count} messages, {result.samples} samples "
            f"in {result.elapsed_s:.2f} s ({result.message_count / result.elapsed_s:,.0f} msgs/s)\n"
        )
    return {
        "output": str(out),
        "samples": result.samples,
        "messages": result.messages_per_topic,
        "message_count": result.message_count,
        "duration_s": result.samples / config.publish_rate,
        "rate_hz": config.publish_rate,
        "seed": config.seed,
        "profile": config.profile.kind,
        "clamped_samples": result.clamped_samples,
        "invalid_samples": result.invalid_samples,
        "operating_point": operating_point_summary(op),
        "elapsed_s": result.elapsed_s,
        "messages_per_s": result.message_count / result.elapsed_s,
    }


# --- replay -----------------------------------------------------------------------------


def cmd_replay(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.replay import plot_replay, replay_bag

    result = replay_bag(args.bag, allan=not args.no_allan)
    out = result.as_dict()
    if result.truncated:
        sys.stderr.write(
            f"cberb replay: {args.bag}: truncated bag; replayed the {out['samples']} samples "
            f"that could be read ({result.recovered_message_count} messages recovered)\n"
        )
    out["plot"] = None
    if args.plot:
        out["plot"] = str(plot_replay(result, args.plot))
    if not args.json:
        return _replay_human(out)
    return out


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.4g}{unit}"
    return f"{value}{unit}"


def _replay_human(out: dict[str, Any]) -> dict[str, Any]:
    """A short table instead of the nested JSON."""
    lines: dict[str, Any] = {
        "bag": out["bag"],
        "samples": (
            f"{out['samples']} ({out['valid_samples']} valid) over {out['duration_s']:.3f} s"
        ),
        "truncated": out["truncated"],
        "command": out["command_source"],
    }
    for topic, agree in out["offline_vs_online"].items():
        lines[f"offline vs {topic}"] = (
            f"identical={agree['identical']} matched={agree['matched']} "
            f"max|diff|={_fmt(agree['max_abs_diff_rad_s'], ' rad/s')}"
        )
    for which, stats in out["errors"].items():
        if stats:
            lines[f"{which} error"] = (
                f"rms={_fmt(stats['rms_rad_s'])} bias={_fmt(stats['bias_rad_s'])} "
                f"max={_fmt(stats['max_abs_error_rad_s'])} rad/s, "
                f"scale factor error={_fmt(stats['scale_factor_error'])}"
            )
    lat = out["latency"]
    lines["tracking lag"] = _fmt(lat["tracking_lag_s"], " s")
    if lat.get("online_log_minus_stamp"):
        lines["online log - stamp"] = _fmt(lat["online_log_minus_stamp"]["median_s"], " s (median)")
    if out["allan"]:
        a = out["allan"]
        lines["allan deviation"] = ", ".join(
            f"{t:g}s:{d:.3g}" for t, d in list(zip(a["tau_s"], a["adev_rad_s"], strict=True))[::3]
        )
    lines["throughput"] = f"{out['messages_per_s']:,.0f} msgs/s ({out['messages_read']} messages)"
    if out["plot"]:
        lines["plot"] = out["plot"]
    return lines


# --- record / play / repair -------------------------------------------------------------


def _ros(module: str) -> Any:
    try:
        return __import__(f"cberb_ros.nodes.{module}", fromlist=["x"])
    except ImportError as exc:
        msg = f"rclpy is not available ({exc}); install ROS 2 or `pip install -e '.[ros]'`"
        raise BagCommandError(msg) from None


def cmd_record(args: argparse.Namespace) -> dict[str, Any]:
    out = Path(args.output_dir)
    if out.exists():
        msg = f"{out}: exists already; a bag is only recorded into a new directory"
        raise BagCommandError(msg)
    topics = [t if t.startswith("/") else "/" + t for t in (args.topics or GYRO_TOPICS)]
    recorder = _ros("recorder")
    import os

    stream = open(os.devnull, "w") if args.quiet else sys.stderr  # noqa: SIM115
    try:
        return dict(
            recorder.record(
                out,
                topics=topics,
                duration_s=args.duration,
                command=command_line(
                    [
                        "cberb",
                        "record",
                        str(out),
                        *(["--duration", repr(args.duration)] if args.duration else []),
                        "--topics",
                        *topics,
                    ]
                ),
                stream=stream,
            )
        )
    finally:
        if args.quiet:
            stream.close()


def cmd_play(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.reader import BagReader

    BagReader(args.bag).close()  # bad input fails before rclpy starts
    player = _ros("player")
    return dict(
        player.play(
            args.bag,
            rate=args.rate,
            loop=args.loop,
            topics=args.topics,
            delay_s=args.delay,
            clock=args.clock,
        )
    )


def cmd_bag_repair(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.repair import repair_bag

    report = repair_bag(args.dir)
    return {
        "bag": str(report.path),
        "messages": dict(report.messages_per_topic),
        "message_count": report.message_count,
        "was_damaged": report.was_damaged,
        "rewritten_files": [str(p) for p in report.rewritten_files],
        "damaged_files": [str(p) for p in report.damaged_files],
        "truncations": [str(t) for t in report.truncations],
    }


# --- registration -----------------------------------------------------------------------


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add the bag subcommands to the ``cberb`` parser."""
    d = GyroConfig()
    n = NoiseSettings()

    p = sub.add_parser(
        "simulate", parents=[common], help="gyro_sim's model offline, straight into a bag"
    )
    p.add_argument("--profile", required=True, choices=SIMULATE_PROFILES, help="rate profile")
    p.add_argument("--amplitude", type=finite_float, default=1.0, metavar="A", help="rad/s (1)")
    p.add_argument("--period", type=positive_float, default=10.0, metavar="S", help="s (10)")
    p.add_argument("--offset", type=finite_float, default=0.0, metavar="R", help="rad/s (0)")
    p.add_argument(
        "--duration", type=positive_float, required=True, metavar="S", help="simulated s"
    )
    p.add_argument(
        "--rate",
        type=_rate_hz,
        default=d.publish_rate,
        metavar="HZ",
        help=f"sample rate, Hz ({d.publish_rate:g})",
    )
    p.add_argument("--seed", type=_seed, default=0, metavar="N", help="noise seed (0)")
    p.add_argument("--output", required=True, metavar="DIR", help="bag directory to create")
    p.add_argument(
        "--vdc-drive",
        type=voltage,
        metavar="V",
        help="drive bias, V (mismatched; without it the drive bias is matched)",
    )
    p.add_argument(
        "--vdc-sense", type=voltage, metavar="V", help=f"sense bias, V ({d.vdc_sense:g})"
    )
    p.add_argument(
        "--mode-match",
        action="store_true",
        help="match the drive frequency to the sense frequency (the default)",
    )
    p.add_argument("--quality-factor", type=positive_float, default=d.quality_factor, metavar="Q")
    p.add_argument(
        "--noise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="tracker noise, lag and drift (--no-noise: the ideal sensor)",
    )
    p.add_argument(
        "--white-noise",
        type=non_negative_float,
        default=n.white_noise_hz_per_sqrt_hz,
        metavar="HZ/RTHZ",
        help="white frequency noise density per tracker",
    )
    p.add_argument(
        "--drift",
        type=non_negative_float,
        default=n.drift_hz_per_sqrt_s,
        metavar="HZ/RTS",
        help="common-mode frequency random walk density",
    )
    p.add_argument(
        "--tracker-bandwidth",
        type=positive_float,
        default=n.tracker_bandwidth_hz,
        metavar="HZ",
        help="tracker -3 dB bandwidth",
    )
    p.add_argument("--sensitive-axis", choices=("x", "y", "z"), default=d.sensitive_axis)
    p.add_argument("--frame-id", default=d.frame_id)
    p.add_argument(
        "--start-ns",
        type=int,
        default=None,
        metavar="NS",
        help="stamp of the first sample (default 1.7e18 ns, fixed for reproducibility)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_simulate_entry)

    p = sub.add_parser(
        "replay",
        parents=[common],
        help="invert a bag's frequencies offline and score the estimates",
    )
    p.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    p.add_argument("--plot", metavar="FILE.png", help="write a plot of rates, errors, latency")
    p.add_argument("--no-allan", action="store_true", help="skip the Allan deviation")
    p.set_defaults(handler=cmd_replay)

    p = sub.add_parser("record", parents=[common], help="record the gyro topics into a bag")
    p.add_argument("output_dir", metavar="OUTPUT_DIR", help="bag directory to create")
    p.add_argument(
        "--duration",
        type=positive_float,
        metavar="S",
        help="stop S seconds after the first message (default: at Ctrl-C)",
    )
    p.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help=f"topics to record (default: {' '.join(GYRO_TOPICS)})",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=cmd_record)

    p = sub.add_parser("play", parents=[common], help="publish a bag back into ROS (+ /clock)")
    p.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    p.add_argument(
        "--rate",
        type=positive_float,
        default=1.0,
        metavar="X",
        help="speed factor: recorded spacing divided by X (1)",
    )
    p.add_argument("--loop", action="store_true", help="restart at the end until Ctrl-C")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    p.add_argument(
        "--delay",
        type=non_negative_float,
        default=0.0,
        metavar="S",
        help="wait S seconds for subscribers before the first message",
    )
    p.add_argument(
        "--clock",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="publish /clock from the bag's log time",
    )
    p.set_defaults(handler=cmd_play)

    p = sub.add_parser(
        "bag-repair",
        parents=[common],
        help="rebuild metadata.yaml and the index of an interrupted bag",
    )
    p.add_argument("dir", metavar="DIR", help="bag directory")
    p.set_defaults(handler=cmd_bag_repair)


def _simulate_entry(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.simulate import DEFAULT_START_NS

    if args.start_ns is None:
        args.start_ns = DEFAULT_START_NS
    return cmd_simulate(args)


__all__ = ["BagCommandError", "config_from_args", "register"]
