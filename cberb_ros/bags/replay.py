"""Offline replay of a gyro bag: invert the recorded frequencies, compare, score (ROS-free).

``replay_bag`` reads ``/modal_frequencies`` and runs the inversion rate_estimator runs
(``RateEstimator.estimate``, i.e. ``invert_rate_unchecked``) over it, at the bag's operating
point. It then compares:

* the offline estimate with each recorded online estimate (``/rate_estimate`` and
  ``/imu/data_raw``, matched by header stamp): same code path, so they must be identical;
* both with the true rate: ``/spin_rate_applied`` (what gyro_sim applied, sample by sample)
  or, in a bag without it, ``/spin_rate_cmd`` held from one command to the next (by header
  stamp), or else the bag's built-in profile, its start fitted to the estimate
  (:mod:`cberb_ros.bags.replay_command`); ``command_source`` says which;
* latencies from stamps, and the Allan deviation of the rate error with its IEEE Std 952
  terms (:mod:`cberb_ros.bags.replay_metrics`, :mod:`cberb_ros.sensor.allan`).

The bag is read in a stream (:mod:`cberb_ros.bags.stream`): chunk by chunk, decoded in bulk,
cut into blocks of ``block_samples`` frequency samples aligned by stamp with the other
topics, and every statistic is accumulated block by block, so memory stays flat but for
the rate error the Allan deviation needs (8 bytes a sample) and the latencies (4 bytes a
message). ``block_samples=None`` reads the bag as one block: the whole-bag path the
streamed one is tested against. The bag may come from any tool
(:mod:`cberb_ros.bags.replay_source` finds its topics and its operating point). A truncated
bag is replayed as far as it can be read, a damaged one from its intact chunks; the result
says how much was lost. The JSON layout of :meth:`ReplayResult.as_dict` is documented in
docs/bags.md; the plot is :func:`cberb_ros.bags.replay_plot.plot_replay`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.cdr import decode_imu, decode_vector3_stamped
from cberb_ros.bags.config import GyroConfig, operating_point_summary
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import Damage
from cberb_ros.bags.payloads import Payloads
from cberb_ros.bags.reader import BagReader
from cberb_ros.bags.replay_command import CommandStream, fit_profile_t0, plan_command
from cberb_ros.bags.replay_metrics import (
    MAX_LAG_S,
    DelayAccumulator,
    ErrorAccumulator,
    FloatArray,
    IntArray,
    LagAccumulator,
    PeriodAccumulator,
    Series,
    allan_deviation,
    error_stats,
    match_stamps,
    tracking_lag_s,
)
from cberb_ros.bags.replay_plot import PlotData, plot_replay
from cberb_ros.bags.replay_source import (
    OperatingPointFlags,
    axes_in,
    find_gyro_topics,
    resolve_config,
)
from cberb_ros.bags.stream import Columns, GrowingArray, Role, StampAligner
from cberb_ros.interfaces import AXES, IMU_DATA_RAW, NS_PER_S, RATE_ESTIMATE
from cberb_ros.model.reduced import OperatingPoint
from cberb_ros.sensor.allan import AllanAccumulator, curve_dict, fit_ieee952
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.operating import max_rate_rad_s

ONLINE_TOPICS = (RATE_ESTIMATE, IMU_DATA_RAW)
DEFAULT_BLOCK_SAMPLES = 1 << 16
"""Frequency samples per block of a streamed replay."""
KEEP_SERIES_SAMPLES = 1 << 20
"""Up to this many samples, the result keeps the full series (``offline``, ``command``...)."""
# The profile start is fitted to about this many samples spread over the bag.
_FIT_SAMPLES = 20_000


@dataclass
class ReplayResult:
    """Outcome of :func:`replay_bag`; ``as_dict`` is the ``cberb replay --json`` object.

    ``offline``, ``valid``, ``online`` and ``command`` hold the full series for bags of up
    to ``KEEP_SERIES_SAMPLES`` samples (or as ``keep_series`` asks), else they are empty;
    ``plot`` always holds the thinned curves the PNG draws.
    """

    path: Path
    config: GyroConfig
    topics: dict[str, int]
    truncated: bool
    truncation: list[str]
    recovered_message_count: int
    t0_ns: int
    samples: int
    valid_samples: int
    duration_s: float
    online_topic: str | None
    command_source: str
    plot: PlotData
    offline: Series | None = None
    valid: npt.NDArray[np.bool_] | None = None
    online: dict[str, Series] = field(default_factory=dict)
    command: FloatArray | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    messages_read: int = 0
    elapsed_s: float = 0.0
    operating_point_from: str = "custom_data"
    damage: tuple[Damage, ...] = ()
    notes: tuple[str, ...] = ()
    steps_read: int = 0
    blocks: int = 0
    axis: str | None = None  # the gyro of a three-axis unit replayed (None: one-axis bag)

    def damaged_summary(self) -> dict[str, Any] | None:
        """The ``damaged`` object: chunks dropped, byte ranges, messages lost (None: intact)."""
        return damaged_summary(self.damage)

    @property
    def op(self) -> OperatingPoint:
        """The operating point replayed: the bag's, or its gyro ``axis``'s."""
        return axis_operating_point(self.config, self.axis)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays of samples, except the Allan curve)."""
        out: dict[str, Any] = {
            "bag": str(self.path),
            "source": self.config.source,
            "seed": self.config.seed,
            "profile": self.config.profile.kind,
            "publish_rate_hz": self.config.publish_rate,
            "sensitive_axis": self.config.sensitive_axis,
            "operating_point": operating_point_summary(self.op),
            "topics": dict(self.topics),
            "truncated": self.truncated,
            "truncation": list(self.truncation),
            "recovered_message_count": self.recovered_message_count,
            "samples": self.samples,
            "valid_samples": self.valid_samples,
            "duration_s": self.duration_s,
            "online_topic": self.online_topic,
            "command_source": self.command_source,
            "operating_point_from": self.operating_point_from,
            "damaged": self.damaged_summary(),
        }
        if self.axis is not None:
            out["axis"] = self.axis
        out.update(self.metrics)
        out["messages_read"] = self.messages_read
        out["elapsed_s"] = self.elapsed_s
        out["messages_per_s"] = self.messages_read / self.elapsed_s if self.elapsed_s > 0 else None
        return out


def axis_operating_point(config: GyroConfig, axis: str | None) -> OperatingPoint:
    """The operating point of a bag's gyro: the configuration's, or gyro ``axis`` of an
    ``xyz`` configuration (its own device and matched drive bias)."""
    if axis is None or not config.three_axes:
        return config.operating_point()
    return config.axes_setup().ops[AXES.index(axis)]


def damaged_summary(damage: Sequence[Damage]) -> dict[str, Any] | None:
    """Damage as JSON: chunks dropped, each byte range, messages lost per topic.

    ``messages_lost`` is null when some damaged range had no message index to tell.
    """
    if not damage:
        return None
    lost: dict[str, int] | None = {}
    for d in damage:
        if d.messages_lost is None:
            lost = None
        elif lost is not None:
            for topic, n in d.messages_lost.items():
                lost[topic] = lost.get(topic, 0) + n
    return {
        "chunks": sum(1 for d in damage if d.kind == "chunk"),
        "byte_ranges": [d.as_dict() for d in damage],
        "messages_lost": lost,
    }


# --- decoding ---------------------------------------------------------------------------


class _Inversion:
    """rate_estimator's filter and call over a block of frequency pairs."""

    def __init__(self, estimator: RateEstimator) -> None:
        self.estimator = estimator

    def __call__(self, payloads: Payloads, log: IntArray) -> Columns:
        freqs = decode_vector3_stamped(payloads)
        lo, hi, z = freqs.xyz[:, 0], freqs.xyz[:, 1], freqs.xyz[:, 2]
        measurable = np.isfinite(lo) & np.isfinite(hi) & np.isin(z, (-1.0, 0.0, 1.0))
        whirl = np.where(measurable, z, 1.0).astype(np.int64)
        rate, ok = self.estimator.estimate(
            np.where(measurable, lo, 1.0), np.where(measurable, hi, 1.0), whirl
        )
        valid = np.asarray(ok & measurable)
        return {
            "stamp": freqs.stamp_ns,
            "log": log,
            "rate": np.where(valid, rate, np.nan),
            "valid": valid,
        }


def imu_rate_decoder(axis: int) -> Any:
    """A stream decoder of ``sensor_msgs/msg/Imu``: stamp, log time, the axis' rate."""

    def decode(payloads: Payloads, log: IntArray) -> Columns:
        batch = decode_imu(payloads)
        return {
            "stamp": batch.stamp_ns,
            "log": log,
            "rate": np.array(batch.angular_velocity_rad_s[:, axis]),
        }

    return decode


def command_decoder(axis: int) -> Any:
    """A stream decoder of the ``Vector3Stamped`` command: stamp and the axis' value."""

    def decode(payloads: Payloads, log: IntArray) -> Columns:
        batch = decode_vector3_stamped(payloads)
        return {"stamp": batch.stamp_ns, "value": np.array(batch.xyz[:, axis])}

    return decode


# --- the streamed replay ----------------------------------------------------------------


@dataclass
class _Agreement:
    messages: int = 0
    matched: int = 0
    before_record: int = 0
    equal: bool = True
    max_diff: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "messages": self.messages,
            "matched": self.matched,
            "unmatched": self.messages - self.matched,
            "before_record": self.before_record,
            # Nothing compared is no agreement: identical only where messages were matched.
            "identical": bool(
                self.equal
                and self.matched > 0
                and self.matched == self.messages - self.before_record
            ),
            "max_abs_diff_rad_s": self.max_diff,
        }


class _Replay:
    """Every statistic of a replay, accumulated block by block."""

    def __init__(
        self,
        config: GyroConfig,
        command: CommandStream,
        online_roles: dict[str, str],
        online_topic: str | None,
        counts: dict[str, int],
        *,
        keep_series: bool,
        allan: bool,
        op: OperatingPoint | None = None,
    ) -> None:
        self.config = config
        self.command = command
        self.online_roles = online_roles  # role -> canonical topic
        self.online_topic = online_topic
        self.max_rate = max_rate_rad_s(config.operating_point() if op is None else op)
        self.samples = self.valid_samples = 0
        self.first_stamp: int | None = None
        self.last_stamp: int | None = None
        self.messages = 0
        self.period = PeriodAccumulator()
        self.err_off = ErrorAccumulator()
        self.err_on = ErrorAccumulator()
        self.lag: LagAccumulator | None = None
        self.clamped = 0
        n_freq = counts.get("freq", 0)
        n_online = counts.get("online", 0)
        self.allan = AllanAccumulator(n_freq) if allan else None
        self.delay_stamp = DelayAccumulator(n_online)
        self.delay_freq = DelayAccumulator(n_online)
        self.agree = {topic: _Agreement() for topic in online_roles.values()}
        self.plot = PlotData(n_freq, n_online)
        self.keep = keep_series
        self._series: dict[str, GrowingArray] = {}

    def _keep(self, key: str, values: npt.NDArray[Any]) -> None:
        if key not in self._series:
            self._series[key] = GrowingArray(values.dtype)
        self._series[key].extend(values)

    def block(self, block: dict[str, Columns]) -> None:
        f = block.get("freq")
        if f is None:
            f = {
                "stamp": np.zeros(0, np.int64),
                "log": np.zeros(0, np.int64),
                "rate": np.zeros(0),
                "valid": np.zeros(0, bool),
            }
        stamps, rate, valid, log = f["stamp"], f["rate"], f["valid"], f["log"]
        n = int(stamps.size)
        self.messages += n + sum(int(c["stamp"].size) for k, c in block.items() if k != "freq")
        if n:
            self.samples += n
            self.valid_samples += int(valid.sum())
            if self.first_stamp is None:
                self.first_stamp = int(stamps[0])
            self.last_stamp = int(stamps[-1])
            self.period.add(stamps)
        cmd = block.get("cmd")
        command = self.command.at(
            stamps,
            cmd["stamp"] if cmd is not None else np.zeros(0, np.int64),
            cmd["value"] if cmd is not None else np.zeros(0),
        )
        if command is not None and n:
            self.err_off.add(rate, command)
            if self.lag is None:
                self.lag = LagAccumulator(self._max_lag_guess(stamps))
            self.lag.add(command, rate)
            if self.allan is not None:
                self.allan.add(rate - command)
            finite = command[np.isfinite(command)]
            self.clamped += int(np.sum(np.abs(finite) > self.max_rate))
        self.plot.add_offline(stamps, rate, command)
        if self.keep:
            for key, values in (("stamp", stamps), ("rate", rate), ("log", log), ("valid", valid)):
                self._keep(f"freq.{key}", values)
            if command is not None:
                self._keep("command", command)
        for role, topic in self.online_roles.items():
            o = block.get(role)
            if o is None:
                continue
            self._online(topic, o, stamps, rate, valid, log, command)

    def _online(
        self,
        topic: str,
        o: Columns,
        stamps: IntArray,
        rate: FloatArray,
        valid: npt.NDArray[np.bool_],
        log: IntArray,
        command: FloatArray | None,
    ) -> None:
        ia, ib = match_stamps(stamps, o["stamp"])
        ia_ok = valid[ia]
        a, b = rate[ia[ia_ok]], o["rate"][ib[ia_ok]]
        agree = self.agree[topic]
        agree.messages += int(o["stamp"].size)
        agree.matched += int(ia_ok.sum())
        # Estimates stamped before the first recorded frequency pair: the recorder joined
        # after their input went by, so the bag cannot reproduce them.
        first = self.first_stamp
        agree.before_record += (
            int(o["stamp"].size) if first is None else int(np.count_nonzero(o["stamp"] < first))
        )
        agree.equal = agree.equal and bool(np.array_equal(a, b))
        if a.size:
            diff = float(np.abs(a - b).max())
            agree.max_diff = diff if agree.max_diff is None else max(agree.max_diff, diff)
        self.plot.add_online(topic, o["stamp"], o["rate"])
        if self.keep:
            for key in ("stamp", "rate", "log"):
                self._keep(f"{topic}.{key}", o[key])
        if topic != self.online_topic:
            return
        if command is not None:
            self.err_on.add(o["rate"][ib], command[ia])
        self.delay_stamp.add(o["log"] - o["stamp"])
        self.delay_freq.add(o["log"][ib] - log[ia])
        self.plot.add_matched(
            stamps[ia],
            o["rate"][ib] - command[ia] if command is not None else None,
            rate[ia] - o["rate"][ib],
            o["stamp"],
            o["log"] - o["stamp"],
        )

    def _max_lag_guess(self, stamps: IntArray) -> int:
        """Shifts the lag search may need: twice what the first block's spacing asks."""
        d = np.diff(stamps)
        d = d[d > 0]
        period = float(np.median(d)) / NS_PER_S if d.size else 1.0 / self.config.publish_rate
        return int(2 * MAX_LAG_S / period) + 2

    def period_s(self) -> float:
        """The median spacing of the frequency stamps (s), else the configured period."""
        median = self.period.median_ns()
        if median is not None and median > 0:
            return median / NS_PER_S
        return 1.0 / self.config.publish_rate

    def metrics(self) -> dict[str, Any]:
        """The metric sections of the ``cberb replay --json`` object."""
        out: dict[str, Any] = {"offline_vs_online": {t: a.as_dict() for t, a in self.agree.items()}}
        has_command = self.command.mode != "none"
        period = self.period_s()
        if has_command:
            online = self.err_on.result() if self.online_topic is not None else None
            out["errors"] = {"offline": self.err_off.result(), "online": online}
        else:
            out["errors"] = {"offline": None, "online": None}
        latency: dict[str, Any] = {"tracking_lag_s": None}
        if has_command and self.lag is not None:
            latency["tracking_lag_s"] = self.lag.result(period)
        if self.online_topic is not None:
            latency["online_log_minus_stamp"] = self.delay_stamp.result()
            latency["online_minus_frequencies_log"] = self.delay_freq.result()
        else:
            latency["online_log_minus_stamp"] = None
            latency["online_minus_frequencies_log"] = None
        out["latency"] = latency
        out["allan"] = None
        if has_command and self.allan is not None:
            curve = self.allan.curve(1.0 / period)
            if curve is not None:
                out["allan"] = {**curve_dict(curve), **fit_ieee952(curve).as_dict()}
        if has_command:
            out["command_clamped_samples"] = self.clamped
        return out

    def series(
        self,
    ) -> tuple[Series | None, npt.NDArray[np.bool_] | None, dict[str, Series], FloatArray | None]:
        """The full series kept (``keep_series``)."""
        if not self.keep:
            return None, None, {}, None
        s = {k: v.values.copy() for k, v in self._series.items()}
        empty_i, empty_f = np.zeros(0, np.int64), np.zeros(0)
        offline = Series(
            s.get("freq.stamp", empty_i), s.get("freq.rate", empty_f), s.get("freq.log", empty_i)
        )
        online = {
            topic: Series(s[f"{topic}.stamp"], s[f"{topic}.rate"], s[f"{topic}.log"])
            for topic in self.online_roles.values()
            if f"{topic}.stamp" in s
        }
        command = s.get("command") if self.command.mode != "none" else None
        if command is None and self.command.mode != "none":
            command = empty_f
        return offline, s.get("freq.valid", np.zeros(0, bool)), online, command


def replay_bag(
    path: str | Path,
    *,
    allan: bool = True,
    flags: OperatingPointFlags | None = None,
    topics: Sequence[str] | None = None,
    block_samples: int | None = DEFAULT_BLOCK_SAMPLES,
    keep_series: bool | None = None,
    axis: str | None = None,
) -> ReplayResult:
    """Replay a gyro bag offline and score it; see the module docstring.

    A three-axis unit's bag (``sensitive_axis`` xyz) is replayed one gyro at a time:
    ``axis`` picks its ``/modal_frequencies/<axis>``, its own operating point and that
    axis of the Imu topics and of the command (``replay_axes`` does all three).

    Args:
        path: Bag directory or .mcap file.
        allan: Whether to compute the Allan deviation.
        flags: Operating-point flags (``cberb replay --vdc-drive ...``): they give the
            operating point of a bag that does not carry one, and override one that does.
        topics: The topics to find the gyro among (``--topics``); None: the whole bag.
        block_samples: Frequency samples per streamed block; None: the bag as one block.
        keep_series: Keep the full series in the result; None: for bags of up to
            ``KEEP_SERIES_SAMPLES`` samples.
        axis: ``x``, ``y`` or ``z``: that gyro of a three-axis unit's bag.

    Raises:
        BagError: Missing path, not a bag, empty directory, no gyro topics, no operating
            point from the bag or the flags, or nothing of the frequency topic intact.
    """
    t_start = time.perf_counter()
    if axis is not None and axis not in AXES:
        msg = f"--axis {axis!r}; allowed: {', '.join(AXES)}"
        raise BagError(msg)
    with BagReader(path) as reader:
        counts = {name: info.message_count for name, info in reader.topics.items()}
        gyro = find_gyro_topics(reader.topics, topics, str(reader.path), axis=axis)
        freq_topic = gyro.frequencies
        reader.require_encoding([freq_topic], "cberb replay")
        if counts[freq_topic] == 0 and not reader.truncated:
            msg = f"{reader.path}: {freq_topic} has no messages"
            raise BagError(msg)
        resolved = resolve_config(reader, gyro, flags)
        config = resolved.config
        if axis is not None and not config.three_axes:
            one = config.sensitive_axis
            msg = f"{reader.path}: --axis {axis}: the bag's gyro is one-axis ({one})"
            raise BagError(msg)
        op = axis_operating_point(config, axis)
        index = config.axis_index if axis is None else AXES.index(axis)
        estimator = RateEstimator(op, config.noise)
        invert = _Inversion(estimator)
        n_freq = counts[freq_topic]

        truth = gyro.truth(counts)
        cmd_count = counts.get(truth) if truth else None
        mode, source = plan_command(
            config,
            cmd_count,
            profile_known=resolved.profile_known,
            applied=truth is not None and truth == gyro.applied,
        )
        t0_fit = None
        if mode == "fit":
            t0_fit = fit_profile_start(reader, freq_topic, invert, config, n_freq)
            mode = "profile" if t0_fit is not None else "none"
            source = source if t0_fit is not None else "none"
        command = CommandStream(config, mode, source, t0_fit)

        roles = {"freq": Role(freq_topic, invert)}
        online_roles: dict[str, str] = {}
        for role, canonical, found in (
            ("est", RATE_ESTIMATE, gyro.rate_estimate),
            ("imu", IMU_DATA_RAW, gyro.imu),
        ):
            # Optional (the online side of the comparison): left out unless it is CDR.
            if found is not None and reader.topics[found].serialization_format == "cdr":
                roles[role] = Role(found, imu_rate_decoder(index))
                online_roles[role] = canonical
        if mode == "topic" and truth is not None:
            roles["cmd"] = Role(truth, command_decoder(index))
        present = {canonical: counts[roles[r].topic] for r, canonical in online_roles.items()}
        online_topic = next((t for t in ONLINE_TOPICS if present.get(t)), None)
        if online_topic is None:
            online_topic = next((t for t in ONLINE_TOPICS if t in present), None)
        n_online = present.get(online_topic, 0) if online_topic else 0
        keep = n_freq <= KEEP_SERIES_SAMPLES if keep_series is None else keep_series
        state = _Replay(
            config,
            command,
            online_roles,
            online_topic,
            {"freq": n_freq, "online": n_online},
            keep_series=keep,
            allan=allan,
            op=op,
        )
        reader.require_encoding([r.topic for r in roles.values()], "cberb replay")
        aligner = StampAligner(roles, "freq", block_samples)
        for step in reader.iter_batches([r.topic for r in roles.values()]):
            for block in aligner.feed(step):
                state.block(block)
        for block in aligner.finish():
            state.block(block)
        truncation = [str(t) for t in reader.truncations]
        damage = reader.damage
        notes = [reader.metadata_problem] if reader.metadata_problem else []
        notes += resolved.notes
        result = ReplayResult(
            path=Path(path),
            config=config,
            topics=counts,
            truncated=reader.truncated,
            truncation=truncation,
            recovered_message_count=reader.recovered_message_count,
            t0_ns=state.first_stamp or 0,
            samples=state.samples,
            valid_samples=state.valid_samples,
            duration_s=_duration_s(state.first_stamp, state.last_stamp),
            online_topic=online_topic,
            command_source=command.source,
            plot=state.plot,
            operating_point_from=resolved.source,
            damage=damage,
            notes=tuple(notes),
            steps_read=aligner.steps,
            blocks=aligner.blocks,
            axis=axis,
        )
    if state.samples == 0:
        msg = (
            f"{reader.path}: nothing of {freq_topic} is intact"
            + (f" ({len(damage)} damaged ranges)" if damage else "")
            + (f"; {truncation[0]}" if truncation else "")
        )
        raise BagError(msg)
    result.metrics = state.metrics()
    result.offline, result.valid, result.online, result.command = state.series()
    result.plot.finish(result.metrics, result.t0_ns)
    result.messages_read = state.messages
    result.elapsed_s = time.perf_counter() - t_start
    return result


def replay_axes(path: str | Path, **options: Any) -> dict[str, ReplayResult]:
    """``replay_bag`` of each gyro of a three-axis unit's bag, by axis (``x``, ``y``, ``z``).

    Raises:
        BagError: as ``replay_bag``; a bag without per-axis frequency topics.
    """
    with BagReader(path) as reader:
        found = axes_in(reader.topics)
    if not found:
        msg = f"{path}: no /modal_frequencies/<axis> topics; not a three-axis unit's bag"
        raise BagError(msg)
    return {a: replay_bag(path, axis=a, **options) for a in found}


def _duration_s(first: int | None, last: int | None) -> float:
    """First to last stamp (s)."""
    if first is None or last is None:
        return 0.0
    return float(last - first) / NS_PER_S


def fit_profile_start(
    reader: BagReader,
    topic: str,
    decode: Callable[[Payloads, IntArray], Columns],
    config: GyroConfig,
    n_expected: int,
) -> int | None:
    """The profile's start fitted to samples spread evenly over the bag (a first pass).

    ``decode`` turns a batch of ``topic`` into columns ``stamp`` and ``rate`` (the offline
    inversion of the frequencies, or one axis of an Imu).

    Every ``n_expected // 20000``-th sample is kept, so the fit sees the whole record in
    bounded memory, the same samples whether the bag is read in blocks or at once.
    """
    stride = max(1, n_expected // _FIT_SAMPLES)
    stamps = GrowingArray(np.int64)
    rates = GrowingArray(np.float64)
    index = 0
    for step in reader.iter_batches([topic]):
        for batch in step.batches:
            cols = decode(batch.payloads, batch.log_time_ns)
            n = int(cols["stamp"].size)
            take = (np.arange(index, index + n) % stride) == 0
            stamps.extend(cols["stamp"][take])
            rates.extend(cols["rate"][take])
            index += n
    if not len(stamps):
        return None
    return fit_profile_t0(config, stamps.values.copy(), rates.values.copy())


__all__ = [
    "DEFAULT_BLOCK_SAMPLES",
    "KEEP_SERIES_SAMPLES",
    "OperatingPointFlags",
    "ReplayResult",
    "Series",
    "allan_deviation",
    "command_decoder",
    "damaged_summary",
    "error_stats",
    "fit_profile_start",
    "fit_profile_t0",
    "imu_rate_decoder",
    "plot_replay",
    "replay_axes",
    "replay_bag",
    "tracking_lag_s",
]
