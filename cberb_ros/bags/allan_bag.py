"""``cberb allan``: the IEEE Std 952 report of a bag's gyro rate, streamed (ROS-free).

The rate is one axis of a ``sensor_msgs/msg/Imu`` topic: gyro_sim's own estimate
(``rate_estimate``, else ``imu/data_raw``, found as replay finds them) or any IMU topic
(``--topic``). Where the bag holds its truth, the analysis is of the rate error: the
gyro's ``/spin_rate_applied`` (else ``/spin_rate_cmd``) held from one value to the next, or
the profile the bag's configuration names (its start fitted to the rate). The bag is read
chunk by chunk; only the rate (error) itself is kept, 8 bytes a sample. :func:`kalibr_yaml`
writes the ``imu.yaml`` that Kalibr takes and ``allan_variance_ros`` writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cberb_ros.bags.cdr import decode_imu
from cberb_ros.bags.config import KEY_PARAMETERS, GyroConfig
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import Damage
from cberb_ros.bags.payloads import Payloads
from cberb_ros.bags.reader import BagReader
from cberb_ros.bags.replay import (
    DEFAULT_BLOCK_SAMPLES,
    command_decoder,
    damaged_summary,
    fit_profile_start,
)
from cberb_ros.bags.replay_command import CommandStream, plan_command
from cberb_ros.bags.replay_metrics import IntArray, PeriodAccumulator
from cberb_ros.bags.replay_source import axes_in, find_gyro_topics
from cberb_ros.bags.stream import Columns, Role, StampAligner
from cberb_ros.interfaces import AXES, IMU, NS_PER_S
from cberb_ros.sensor.allan import AllanAccumulator, AllanCurve, NoiseFit, curve_dict, fit_ieee952


@dataclass
class AllanReport:
    """Outcome of :func:`allan_bag`; ``as_dict`` is the ``cberb allan --json`` object."""

    path: Path
    topic: str
    axis: str
    error_of: str
    samples: int
    rate_hz: float
    duration_s: float
    curve: AllanCurve
    fit: NoiseFit
    truncated: bool = False
    damage: tuple[Damage, ...] = ()
    notes: tuple[str, ...] = field(default=())
    budget: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The JSON keys (see docs/bags.md)."""
        out: dict[str, Any] = {
            "bag": str(self.path),
            "topic": self.topic,
            "axis": self.axis,
            "of": self.error_of,
            "samples": self.samples,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
        }
        out.update(curve_dict(self.curve))
        out.update(self.fit.as_dict())
        out["truncated"] = self.truncated
        out["damaged"] = damaged_summary(self.damage)
        out["budget"] = self.budget
        return out


def predicted_budget(config: GyroConfig, axis: str = "x") -> dict[str, Any] | None:
    """The noise budget (``cberb budget``) of the configuration a bag was made with (of a
    three-axis unit: gyro ``axis``'s own operating point).

    The budget holds at the profile's rate where that is a constant one away from zero,
    else at the budget's default rate. None when the configuration's operating point or
    amplitudes give no budget (the reason is the budget's own error).
    """
    from cberb_ros.model.errors import CberbError
    from cberb_ros.sensor.budget import DEFAULT_RATE_RAD_S, MIN_RATE_RAD_S, budget_of

    profile = config.profile
    rate = profile.offset_rad_s + profile.amplitude_rad_s
    if profile.kind != "constant" or abs(rate) < MIN_RATE_RAD_S:
        rate = DEFAULT_RATE_RAD_S
    values = config.parameters()
    try:
        op = config.axes_setup().ops[AXES.index(axis)] if config.three_axes else None
        b = budget_of(values, op=op, rate_rad_s=rate)
    except (CberbError, ValueError):
        return None
    full = b.as_dict()
    keys = (
        "rate_rad_s",
        "arw_rad_s_per_sqrt_hz",
        "arw_deg_per_sqrt_h",
        "bias_instability_rad_s",
        "bias_instability_deg_per_h",
        "rate_random_walk_rad_s_per_sqrt_s",
        "dominant",
        "grade",
    )
    return {k: full[k] for k in keys}


def _choose_topic(reader: BagReader, topic: str | None) -> tuple[str, Any]:
    """The Imu topic to analyse, and the gyro's topics when the bag is a gyro bag (of a
    three-axis unit: its x gyro's, whose command and Imu topics the others share)."""
    imus = [t for t, info in reader.topics.items() if info.msgtype == IMU]
    unit = next(iter(axes_in(reader.topics)), None)
    if topic is not None:
        name = topic if topic.startswith("/") else "/" + topic
        if name not in reader.topics:
            msg = f"{reader.path}: no topic {name} (topics: {sorted(reader.topics)})"
            raise BagError(msg)
        if reader.topics[name].msgtype != IMU:
            msg = f"{reader.path}: {name} is a {reader.topics[name].msgtype}; --topic takes {IMU}"
            raise BagError(msg)
        try:
            gyro = find_gyro_topics(reader.topics, None, str(reader.path), axis=unit)
        except BagError:
            gyro = None
        return name, gyro
    try:
        gyro = find_gyro_topics(reader.topics, None, str(reader.path), axis=unit)
    except BagError:
        gyro = None
    if gyro is not None:
        for found in (gyro.rate_estimate, gyro.imu):
            if found is not None and reader.topics[found].message_count:
                return found, gyro
    if len(imus) == 1:
        return imus[0], gyro
    if not imus:
        msg = (
            f"{reader.path}: no {IMU} topic to analyse (topics: {sorted(reader.topics) or 'none'})"
        )
        raise BagError(msg)
    msg = f"{reader.path}: several {IMU} topics {sorted(imus)}; choose one with --topic"
    raise BagError(msg)


def allan_bag(
    path: str | Path,
    *,
    topic: str | None = None,
    axis: str | None = None,
    block_samples: int | None = DEFAULT_BLOCK_SAMPLES,
) -> AllanReport:
    """The Allan deviation of a bag's rate (error) and its IEEE Std 952 terms.

    Args:
        path: Bag directory or .mcap file.
        topic: The Imu topic; None: gyro_sim's own, or the bag's only Imu topic.
        axis: ``x``, ``y`` or ``z``; None: the bag's sensitive axis, else ``x``.
        block_samples: Rate samples per streamed block; None: the bag as one block.

    Raises:
        BagError: No Imu topic (or several and none chosen), too few samples, or a bag
            that cannot be read.
    """
    if axis is not None and axis not in AXES:
        msg = f"--axis {axis!r}; allowed: {', '.join(AXES)}"
        raise BagError(msg)
    with BagReader(path) as reader:
        name, gyro = _choose_topic(reader, topic)
        custom = reader.read_custom_data()
        config = (
            GyroConfig.from_custom_data(custom, where=str(reader.path))
            if custom.get(KEY_PARAMETERS)
            else None
        )
        one_axis = config is not None and not config.three_axes
        axis_name = axis or (config.sensitive_axis if config is not None and one_axis else "x")
        index = AXES.index(axis_name)
        reader.require_encoding([name], "cberb allan")
        counts = {t: i.message_count for t, i in reader.topics.items()}
        n_rate = counts[name]
        cmd_topic = gyro.truth(counts) if gyro is not None else None
        cmd_count = counts.get(cmd_topic) if cmd_topic else None
        if config is not None:
            applied = gyro is not None and cmd_topic == gyro.applied
            mode, source = plan_command(config, cmd_count, profile_known=True, applied=applied)
        elif cmd_count:
            mode, source = "topic", str(cmd_topic)
        else:
            mode, source = "none", "none"
        rate_decoder = _rate_decoder(index)
        t0 = None
        if mode == "fit" and config is not None:
            t0 = fit_profile_start(reader, name, rate_decoder, config, n_rate)
            mode = "profile" if t0 is not None else "none"
        stream = CommandStream(config or GyroConfig(), mode, source, t0)
        roles = {"rate": Role(name, rate_decoder)}
        if mode == "topic" and cmd_topic is not None:
            roles["cmd"] = Role(cmd_topic, command_decoder(index))
        acc = AllanAccumulator(n_rate)
        period = PeriodAccumulator()
        samples, first, last = 0, None, None
        reader.require_encoding([r.topic for r in roles.values()], "cberb allan")
        aligner = StampAligner(roles, "rate", block_samples)

        def take(block: dict[str, Columns]) -> None:
            nonlocal samples, first, last
            r = block.get("rate")
            if r is None or not r["stamp"].size:
                return
            stamps, rate = r["stamp"], r["rate"]
            cmd = block.get("cmd")
            truth = stream.at(
                stamps,
                cmd["stamp"] if cmd is not None else np.zeros(0, np.int64),
                cmd["value"] if cmd is not None else np.zeros(0),
            )
            acc.add(rate if truth is None else rate - truth)
            period.add(stamps)
            samples += int(stamps.size)
            first = int(stamps[0]) if first is None else first
            last = int(stamps[-1])

        for step in reader.iter_batches([r.topic for r in roles.values()]):
            for block in aligner.feed(step):
                take(block)
        for block in aligner.finish():
            take(block)
        truncated = reader.truncated
        damage = reader.damage
        notes = (reader.metadata_problem,) if reader.metadata_problem else ()
    median = period.median_ns()
    if median is None or median <= 0 or len(acc) < 8:
        msg = f"{reader.path}: {name} has {len(acc)} usable samples; the Allan deviation needs 8"
        raise BagError(msg)
    rate_hz = NS_PER_S / median
    curve = acc.curve(rate_hz)
    assert curve is not None
    error_of = "rate" if mode == "none" else f"rate error against {source}"
    return AllanReport(
        path=Path(path),
        topic=name,
        axis=axis_name,
        error_of=error_of,
        samples=samples,
        rate_hz=rate_hz,
        duration_s=0.0 if first is None or last is None else (last - first) / NS_PER_S,
        curve=curve,
        fit=fit_ieee952(curve),
        truncated=truncated,
        damage=damage,
        notes=notes,
        budget=predicted_budget(config, axis_name) if config is not None else None,
    )


def _rate_decoder(axis: int) -> Any:
    def decode(payloads: Payloads, log: IntArray) -> Columns:
        batch = decode_imu(payloads)
        return {"stamp": batch.stamp_ns, "rate": np.array(batch.angular_velocity_rad_s[:, axis])}

    return decode


def _bound_k(curve: AllanCurve) -> float:
    """The largest K the longest reliable point allows: sigma >= K sqrt(tau / 3)."""
    ok = curve.reliable
    tau, dev = (curve.tau_s[ok], curve.adev[ok]) if ok.any() else (curve.tau_s, curve.adev)
    return float(dev[-1] * math.sqrt(3.0 / tau[-1]))


def _bound_n(curve: AllanCurve) -> float:
    """The largest N the shortest point allows: sigma >= N / sqrt(tau)."""
    return float(curve.adev[0] * math.sqrt(curve.tau_s[0]))


def kalibr_yaml(report: AllanReport) -> str:
    """The ``imu.yaml`` of Kalibr (and ``allan_variance_ros``) for the report's gyro.

    ``gyroscope_noise_density`` is N (rad/s/sqrt(Hz)) and ``gyroscope_random_walk`` is K
    (rad/s^2/sqrt(Hz)). A term the data does not show is written as the largest value the
    curve allows, and says so in a comment. Kalibr also needs the accelerometer's two
    entries; this gyroscope has none, so they are left to the accelerometer's own analysis.
    """
    fit, curve = report.fit, report.curve
    n = fit.arw_rad_s_per_sqrt_hz
    k = fit.rate_random_walk_rad_s_per_sqrt_s
    n_note = "" if n is not None else "  # upper bound: no -1/2 slope in the data"
    k_note = (
        "" if k is not None else "  # upper bound: no +1/2 slope in the data (record too short)"
    )
    n_value = n if n is not None else _bound_n(curve)
    k_value = k if k is not None else _bound_k(curve)
    lines = [
        f"# Gyroscope noise of {report.path.name} ({report.topic}, axis {report.axis}),",
        f"# {report.error_of}, {report.samples} samples over {report.duration_s:.1f} s:",
        "# IEEE Std 952 fit of the overlapping Allan deviation (cberb allan).",
        "# Kalibr also needs accelerometer_noise_density and accelerometer_random_walk;",
        "# this gyroscope has no accelerometer: add them from the accelerometer's analysis.",
        f"gyroscope_noise_density: {n_value!r}  # rad/s/sqrt(Hz){n_note}",
        f"gyroscope_random_walk: {k_value!r}  # rad/s^2/sqrt(Hz){k_note}",
        f"rostopic: {report.topic}",
        f"update_rate: {report.rate_hz!r}  # Hz",
    ]
    return "\n".join(lines) + "\n"


def write_kalibr(report: AllanReport, out: str | Path) -> Path:
    """Write :func:`kalibr_yaml` to ``out``.

    Raises:
        BagError: The file cannot be written.
    """
    target = Path(out)
    try:
        target.write_text(kalibr_yaml(report), encoding="utf-8")
    except OSError as exc:
        msg = f"{target}: cannot write the Kalibr file: {exc.strerror or exc}"
        raise BagError(msg) from None
    return target


__all__ = ["AllanReport", "allan_bag", "kalibr_yaml", "write_kalibr"]
