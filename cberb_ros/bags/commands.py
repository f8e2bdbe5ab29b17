"""``cberb`` subcommands of the bag layer: simulate, replay, allan, record, play, bag-repair.

Registered by ``cberb_ros.cli`` through :func:`register`. ``simulate``, ``replay``,
``allan`` and ``bag-repair`` are ROS-free; ``record`` and ``play`` need rclpy
(``cberb_ros.nodes``), loaded only when they run. Handlers return a dict (printed as JSON
with ``--json``); bad input raises a ``CberbError``/``ValueError``, which the CLI prints as
one line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cberb_ros.argtypes import (
    GYRO_SIM_SET_HELP,
    add_bias_options,
    add_set_option,
    non_negative_float,
    path_text,
    positive_float,
    setting_value,
)
from cberb_ros.bags.config import GyroConfig, command_line
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.repair_command import cmd_bag_repair
from cberb_ros.interfaces import AXES, RECORD_TOPICS
from cberb_ros.sensor.profiles import PROFILE_KINDS
from cberb_ros.sensor.settings import (
    GYRO_SIM,
    Setting,
    defaults,
    for_node,
    setting,
    values_from_options,
)

SIMULATE_PROFILES = tuple(k for k in PROFILE_KINDS if k != "none")
# Settings whose flags ``cberb simulate`` handles itself: the profile and sampling lead the
# recorded command line, and the biases follow the --mode-match / --vdc-drive rule.
_LEADING = ("profile", "profile_amplitude", "profile_period", "profile_offset")
_SAMPLING = ("publish_rate", "seed")
_BIASES = ("mode_match", "vdc_drive", "vdc_sense")


class BagCommandError(BagError):
    """Bad options of a bag subcommand."""


def _flag_settings() -> list[Setting]:
    """The settings that ``cberb simulate`` takes as flags of their own, in schema order."""
    return [s for s in for_node(GYRO_SIM) if s.cli_flag]


def _generic_flag_settings() -> list[Setting]:
    special = {*_LEADING, *_SAMPLING, *_BIASES}
    return [s for s in _flag_settings() if s.name not in special]


# --- simulate ---------------------------------------------------------------------------


def simulate_command_line(args: argparse.Namespace, values: Mapping[str, Any]) -> str:
    """The canonical ``cberb simulate`` command line of parsed options (every option given)."""
    argv = ["cberb", "simulate", "--profile", str(values["profile"])]
    for name in _LEADING[1:]:
        argv += [setting(name).cli_flag, repr(values[name])]
    argv += ["--duration", repr(args.duration)]
    for name in _SAMPLING:
        argv += [setting(name).cli_flag, repr(values[name])]
    if values["mode_match"]:
        argv.append("--mode-match")
    else:
        argv += ["--vdc-drive", repr(values["vdc_drive"])]
    if args.vdc_sense is not None:
        argv += ["--vdc-sense", repr(values["vdc_sense"])]
    for s in _generic_flag_settings():
        value = values[s.name]
        if s.when and not values[s.when]:
            continue
        if s.kind == "bool":
            argv.append(s.cli_flag if value else "--no-" + s.cli_flag.removeprefix("--"))
            continue
        argv += [s.cli_flag, value if s.kind == "string" else repr(value)]
    for item in args.set:
        argv += ["--set", item]
    if args.start_ns is not None:
        argv += ["--start-ns", str(args.start_ns)]
    argv += ["--output", str(args.output)]
    return command_line(argv)


def config_from_args(args: argparse.Namespace) -> GyroConfig:
    """The simulation configuration of ``cberb simulate`` options.

    Flags first, then ``--set NAME=VALUE`` (any gyro_sim setting, device fields included).
    """
    flags = {s.name: getattr(args, s.name) for s in _flag_settings() if s.name not in _BIASES}
    values = values_from_options(
        vdc_drive=args.vdc_drive,
        vdc_sense=args.vdc_sense,
        mode_match=args.mode_match,
        assignments=args.set,
        base={**defaults(GYRO_SIM), **flags},
    )
    if values["input"] != "command":
        msg = (
            f"--set input={values['input']}: cberb simulate drives the sensor from its profile "
            "and has no truth topic; allowed: input=command"
        )
        raise BagCommandError(msg)
    return GyroConfig.from_parameters(
        values, source="simulate", command=simulate_command_line(args, values)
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


def replay_flags(args: argparse.Namespace) -> Any:
    """The operating-point flags of ``cberb replay`` / ``cberb allan``."""
    from cberb_ros.bags.replay_source import OperatingPointFlags

    return OperatingPointFlags(
        vdc_drive=args.vdc_drive,
        vdc_sense=args.vdc_sense,
        mode_match=args.mode_match,
        assignments=tuple(args.set),
    )


def damage_line(command: str, bag: str, damaged: Mapping[str, Any]) -> str:
    """One stderr line: what of a damaged bag was skipped."""
    ranges = damaged["byte_ranges"]
    where = ", ".join(f"{Path(r['file']).name} {r['start']}-{r['end']}" for r in ranges[:3])
    more = f" and {len(ranges) - 3} more" if len(ranges) > 3 else ""
    lost = damaged["messages_lost"]
    lost_text = "messages lost: unknown" if lost is None else f"{sum(lost.values())} messages lost"
    return (
        f"cberb {command}: {bag}: damaged bag; {damaged['chunks']} chunk(s) dropped "
        f"(bytes {where}{more}), {lost_text}; replayed what is intact\n"
    )


# Keys of a three-axis replay that belong to the bag, not to one gyro (kept at the top).
_BAG_KEYS = (
    "bag",
    "source",
    "seed",
    "profile",
    "publish_rate_hz",
    "sensitive_axis",
    "topics",
    "truncated",
    "truncation",
    "recovered_message_count",
    "operating_point_from",
    "damaged",
)


def cmd_replay(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.reader import BagReader
    from cberb_ros.bags.replay_source import axes_in

    with BagReader(args.bag) as reader:
        unit = axes_in(reader.topics)
    if unit and args.axis is None and not args.topics:
        return _replay_axes(args, unit)
    return _replay_one(args, args.axis)


def _replay_axes(args: argparse.Namespace, axes: tuple[str, ...]) -> dict[str, Any]:
    """A three-axis unit's bag: each gyro replayed, its results under ``axes.<axis>``."""
    per_axis: dict[str, Any] = {}
    for a in axes:
        plot = None
        if args.plot:
            path = Path(args.plot)
            plot = str(path.with_name(f"{path.stem}_{a}{path.suffix or '.png'}"))
        per_axis[a] = _replay_one(args, a, plot=plot, json_out=True)
    first = per_axis[axes[0]]
    out: dict[str, Any] = {k: first[k] for k in _BAG_KEYS if k in first}
    out["axes"] = {
        a: {k: v for k, v in r.items() if k not in _BAG_KEYS} for a, r in per_axis.items()
    }
    if args.json:
        return out
    lines: dict[str, Any] = {"bag": out["bag"], "sensitive_axis": out["sensitive_axis"]}
    for a, r in per_axis.items():
        for k, v in _replay_human(r).items():
            if k != "bag":
                lines[f"{a}: {k}"] = v
    return lines


def _replay_one(
    args: argparse.Namespace,
    axis: str | None,
    *,
    plot: str | None = None,
    json_out: bool = False,
) -> dict[str, Any]:
    from cberb_ros.bags.replay import plot_replay, replay_bag

    result = replay_bag(
        args.bag,
        allan=not args.no_allan,
        flags=replay_flags(args),
        topics=args.topics,
        axis=axis,
    )
    args_plot = plot if plot is not None else args.plot
    out = result.as_dict()
    for note in result.notes:
        sys.stderr.write(f"cberb replay: {note}\n")
    if result.truncated:
        sys.stderr.write(
            f"cberb replay: {args.bag}: truncated bag; replayed the {out['samples']} samples "
            f"that could be read ({result.recovered_message_count} messages recovered)\n"
        )
    if out["damaged"]:
        sys.stderr.write(damage_line("replay", args.bag, out["damaged"]))
    out["plot"] = None
    if args_plot:
        out["plot"] = str(plot_replay(result, args_plot))
    if not args.json and not json_out:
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
        "damaged": bool(out["damaged"]),
        "operating point from": out["operating_point_from"],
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


# --- allan -----------------------------------------------------------------------------


def cmd_allan(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.allan_bag import allan_bag, write_kalibr
    from cberb_ros.bags.allan_plot import plot_allan

    report = allan_bag(args.bag, topic=args.topic, axis=args.axis)
    out = report.as_dict()
    for note in report.notes:
        sys.stderr.write(f"cberb allan: {note}\n")
    if out["damaged"]:
        sys.stderr.write(damage_line("allan", args.bag, out["damaged"]))
    out["plot"] = None
    if args.plot:
        title = f"{report.topic} ({report.axis})"
        # The noise budget of the bag's configuration, dashed, where the bag carries one.
        out["plot"] = str(
            plot_allan(report.curve, report.fit, args.plot, prediction=report.budget, title=title)
        )
    out["kalibr"] = str(write_kalibr(report, args.kalibr)) if args.kalibr else None
    if not args.json:
        return _allan_human(out)
    return out


def _allan_human(out: dict[str, Any]) -> dict[str, Any]:
    lines: dict[str, Any] = {
        "bag": out["bag"],
        "topic": f"{out['topic']} axis {out['axis']} ({out['of']})",
        "samples": f"{out['samples']} at {out['rate_hz']:.6g} Hz over {out['duration_s']:.1f} s",
        "angle random walk": (
            f"{_fmt(out['arw_rad_s_per_sqrt_hz'])} rad/s/sqrt(Hz) = "
            f"{_fmt(out['arw_deg_per_sqrt_h'])} deg/sqrt(h)"
        ),
        "bias instability": (
            f"{_fmt(out['bias_instability_rad_s'])} rad/s = "
            f"{_fmt(out['bias_instability_deg_per_h'])} deg/h"
        ),
        "rate random walk": f"{_fmt(out['rate_random_walk_rad_s_per_sqrt_s'])} rad/s/sqrt(s)",
        "grade": out["grade"] or "n/a",
    }
    b = out["budget"]
    if b is not None:
        lines["budget (predicted)"] = (
            f"N={_fmt(b['arw_rad_s_per_sqrt_hz'])} rad/s/sqrt(Hz), "
            f"B={_fmt(b['bias_instability_rad_s'])} rad/s, grade {b['grade']}"
        )
    for key in ("plot", "kalibr"):
        if out[key]:
            lines[key] = out[key]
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
    topics = [t if t.startswith("/") else "/" + t for t in (args.topics or RECORD_TOPICS)]
    recorder = _ros("recorder")
    import os

    stream = open(os.devnull, "w") if args.quiet else sys.stderr  # noqa: SIM115
    try:
        summary = dict(
            recorder.record(
                out,
                topics=topics,
                duration_s=args.duration,
                wait_s=args.wait,
                command=command_line(
                    [
                        "cberb",
                        "record",
                        str(out),
                        *(["--duration", repr(args.duration)] if args.duration else []),
                        *(["--wait", repr(args.wait)] if args.wait is not None else []),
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
    if summary["message_count"] == 0:
        waited = args.wait if args.wait is not None else args.duration
        within = f"within {waited:g} s" if args.duration else "before the stop"
        sys.stderr.write(
            f"cberb record: {out}: no message on {', '.join(topics)} {within}; the bag is empty\n"
        )
    return summary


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


# --- registration -----------------------------------------------------------------------


def _help(s: Setting) -> str:
    unit = f", {s.unit}" if s.unit else ""
    return f"{s.doc}{unit} ({s.default})"


def _subcommand(
    sub: Any, common: argparse.ArgumentParser, name: str, text: str, description: str = ""
) -> Any:
    return sub.add_parser(name, parents=[common], help=text, description=description or None)


def _metavar(s: Setting) -> str:
    if s.kind == "integer":
        return "N"
    if s.kind == "string":
        return "TEXT"
    return s.unit.upper().replace("SQRT(HZ)", "RTHZ").replace("SQRT(S)", "RTS") or "X"


def _add_simulate(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subcommand(
        sub,
        common,
        "simulate",
        "gyro_sim's model offline, straight into a bag",
        "Default operating point: gyro_sim's, the mode-matched point at "
        f"{setting('vdc_sense').default:g} V sense bias (the drive bias matched to it); "
        "--vdc-drive gives a mismatched one.",
    )
    p.add_argument(
        "--profile",
        dest="profile",
        required=True,
        choices=SIMULATE_PROFILES,
        help="rate profile",
    )
    p.add_argument(
        "--duration", type=positive_float, required=True, metavar="S", help="simulated s"
    )
    p.add_argument("--output", required=True, metavar="DIR", help="bag directory to create")
    add_bias_options(
        p,
        drive_help="drive bias, V (mismatched; without it the drive bias is matched)",
        sense_help=f"sense bias, V ({setting('vdc_sense').default:g})",
    )
    # Every other flag of a setting: type, range, default and help from the schema.
    for s in _flag_settings():
        if s.name in (*_BIASES, "profile"):
            continue
        kw: dict[str, Any] = {"dest": s.name, "default": s.default, "help": s.doc}
        if s.kind == "bool":
            kw["action"] = argparse.BooleanOptionalAction
        elif s.choices:
            kw["choices"] = s.choices
        else:
            kw.update(type=setting_value(s, high=s.flag_high), metavar=_metavar(s), help=_help(s))
        p.add_argument(s.cli_flag, **kw)
    p.add_argument(
        "--start-ns",
        type=int,
        default=None,
        metavar="NS",
        help="stamp of the first sample (default 1.7e18 ns, fixed for reproducibility)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set_option(p, GYRO_SIM_SET_HELP + "; applied after the flags")
    p.set_defaults(handler=_simulate_entry)


def _add_replay(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subcommand(
        sub, common, "replay", "invert a bag's frequencies offline and score the estimates"
    )
    p.add_argument("bag", type=path_text, metavar="BAG", help="bag directory or .mcap file")
    p.add_argument("--plot", metavar="FILE.png", help="write a plot of rates, errors, latency")
    p.add_argument("--no-allan", action="store_true", help="skip the Allan deviation")
    p.add_argument(
        "--axis",
        choices=AXES,
        help="one gyro of a three-axis unit's bag (default: each, under 'axes' in the JSON)",
    )
    _operating_point_options(p)
    p.set_defaults(handler=cmd_replay)


def _operating_point_options(p: argparse.ArgumentParser) -> None:
    """Flags that give (or override) a bag's operating point, and the gyro's topics."""
    add_bias_options(
        p,
        drive_help="drive bias, V: mismatched (overrides the bag's operating point)",
        sense_help="sense bias, V",
    )
    p.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help="the gyro's topics when the bag holds several (found by type and name)",
    )
    add_set_option(
        p,
        "set a gyro_sim setting of the operating point the inversion uses, over the bag's "
        "(repeatable; names and ranges in docs/nodes.md), e.g. vdc_sense=5.0",
    )


def _add_allan(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "allan",
        parents=[common],
        help="IEEE 952 noise terms (ARW, bias instability, RRW) of a bag's gyro rate",
    )
    p.add_argument("bag", type=path_text, metavar="BAG", help="bag directory or .mcap file")
    p.add_argument(
        "--topic",
        metavar="T",
        help="sensor_msgs/msg/Imu topic (default: gyro_sim's, or the bag's only Imu topic)",
    )
    p.add_argument(
        "--axis",
        choices=("x", "y", "z"),
        help="angular velocity axis (default: the bag's sensitive axis, else x)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="write the Allan deviation and its fit")
    p.add_argument("--kalibr", metavar="FILE.yaml", help="write a Kalibr imu.yaml")
    p.set_defaults(handler=cmd_allan)


def _add_record(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subcommand(sub, common, "record", "record the gyro topics into a bag")
    p.add_argument(
        "output_dir", type=path_text, metavar="OUTPUT_DIR", help="bag directory to create"
    )
    stop = (
        "stop S seconds after the first message, or after S seconds with none (an empty "
        "bag, exit 0); default: at Ctrl-C"
    )
    p.add_argument("--duration", type=positive_float, metavar="S", help=stop)
    p.add_argument(
        "--wait",
        type=positive_float,
        metavar="S",
        help="with --duration: seconds to wait for a first message (default: the duration)",
    )
    p.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help=f"topics to record (default: {' '.join(RECORD_TOPICS)})",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=cmd_record)


def _add_play(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subcommand(sub, common, "play", "publish a bag back into ROS (+ /clock)")
    p.add_argument("bag", type=path_text, metavar="BAG", help="bag directory or .mcap file")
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
    p.add_argument(
        "--quiet",
        action="store_true",
        help="accepted as by the other bag commands (play writes no progress lines)",
    )
    p.set_defaults(handler=cmd_play)


def _add_bag_repair(sub: Any, common: argparse.ArgumentParser) -> None:
    p = _subcommand(
        sub, common, "bag-repair", "rebuild metadata.yaml and the index of an interrupted bag"
    )
    p.add_argument("dir", type=path_text, metavar="DIR", help="bag directory")
    p.set_defaults(handler=cmd_bag_repair)


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add the bag subcommands to the ``cberb`` parser."""
    for add in (_add_simulate, _add_replay, _add_allan, _add_record, _add_play, _add_bag_repair):
        add(sub, common)


def _simulate_entry(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.simulate import DEFAULT_START_NS

    if args.start_ns is None:
        args.start_ns = DEFAULT_START_NS
    return cmd_simulate(args)


__all__ = ["BagCommandError", "config_from_args", "register"]
