"""Offline replay of a gyro bag: invert the recorded frequencies, compare, score (ROS-free).

``replay_bag`` reads ``/modal_frequencies`` and runs the inversion rate_estimator runs
(``RateEstimator.estimate``, i.e. ``invert_rate_unchecked``) over all of it at once, at the
operating point the bag carries (``GyroConfig.from_custom_data``). It then compares:

* the offline estimate with each recorded online estimate (``/rate_estimate`` and
  ``/imu/data_raw``, matched by header stamp): same code path, so they must be identical;
* both with the commanded rate: ``/spin_rate_cmd`` held from one command to the next
  (by header stamp), or else the bag's built-in profile, its start fitted to the estimate
  (:mod:`cberb_ros.bags.replay_command`);
* latencies from stamps, and the Allan deviation of the rate error
  (:mod:`cberb_ros.bags.replay_metrics`).

The bag may come from any tool (:mod:`cberb_ros.bags.replay_source` finds its topics and its
operating point). A truncated bag is replayed as far as it can be read, a damaged one from
its intact chunks; the result says how much was lost.
The JSON layout of :meth:`ReplayResult.as_dict` is documented in docs/bags.md; the plot
is :func:`cberb_ros.bags.replay_plot.plot_replay`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.cdr import decode_imu, decode_vector3_stamped
from cberb_ros.bags.config import GyroConfig, operating_point_summary
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_records import Damage
from cberb_ros.bags.reader import BagReader
from cberb_ros.bags.replay_command import commanded_rate, fit_profile_t0
from cberb_ros.bags.replay_metrics import (
    FloatArray,
    IntArray,
    Series,
    allan_deviation,
    error_stats,
    replay_metrics,
    tracking_lag_s,
)
from cberb_ros.bags.replay_plot import plot_replay
from cberb_ros.bags.replay_source import (
    OperatingPointFlags,
    find_gyro_topics,
    resolve_config,
)
from cberb_ros.interfaces import IMU_DATA_RAW, NS_PER_S, RATE_ESTIMATE
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.operating import max_rate_rad_s

ONLINE_TOPICS = (RATE_ESTIMATE, IMU_DATA_RAW)


@dataclass
class ReplayResult:
    """Outcome of :func:`replay_bag`; ``as_dict`` is the ``cberb replay --json`` object."""

    path: Path
    config: GyroConfig
    topics: dict[str, int]
    truncated: bool
    truncation: list[str]
    recovered_message_count: int
    t0_ns: int
    offline: Series
    valid: npt.NDArray[np.bool_]
    online: dict[str, Series]
    online_topic: str | None
    command: FloatArray | None
    command_source: str
    metrics: dict[str, Any] = field(default_factory=dict)
    messages_read: int = 0
    elapsed_s: float = 0.0
    operating_point_from: str = "custom_data"
    damage: tuple[Damage, ...] = ()
    notes: tuple[str, ...] = ()

    def damaged_summary(self) -> dict[str, Any] | None:
        """The ``damaged`` object: chunks dropped, byte ranges, messages lost (None: intact)."""
        return damaged_summary(self.damage)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays of samples, except the Allan curve)."""
        out: dict[str, Any] = {
            "bag": str(self.path),
            "source": self.config.source,
            "seed": self.config.seed,
            "profile": self.config.profile.kind,
            "publish_rate_hz": self.config.publish_rate,
            "sensitive_axis": self.config.sensitive_axis,
            "operating_point": operating_point_summary(self.config.operating_point()),
            "topics": dict(self.topics),
            "truncated": self.truncated,
            "truncation": list(self.truncation),
            "recovered_message_count": self.recovered_message_count,
            "samples": int(self.offline.stamp_ns.size),
            "valid_samples": int(self.valid.sum()),
            "duration_s": _duration_s(self.offline.stamp_ns),
            "online_topic": self.online_topic,
            "command_source": self.command_source,
            "operating_point_from": self.operating_point_from,
            "damaged": self.damaged_summary(),
        }
        out.update(self.metrics)
        out["messages_read"] = self.messages_read
        out["elapsed_s"] = self.elapsed_s
        out["messages_per_s"] = self.messages_read / self.elapsed_s if self.elapsed_s > 0 else None
        return out


def _duration_s(stamps: IntArray) -> float:
    """First to last stamp (s)."""
    return float(stamps[-1] - stamps[0]) / NS_PER_S if stamps.size > 1 else 0.0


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


def replay_bag(
    path: str | Path,
    *,
    allan: bool = True,
    flags: OperatingPointFlags | None = None,
    topics: Sequence[str] | None = None,
) -> ReplayResult:
    """Replay a gyro bag offline and score it; see the module docstring.

    Args:
        path: Bag directory or .mcap file.
        allan: Whether to compute the Allan deviation.
        flags: Operating-point flags (``cberb replay --vdc-drive ...``): they give the
            operating point of a bag that does not carry one, and override one that does.
        topics: The topics to find the gyro among (``--topics``); None: the whole bag.

    Raises:
        BagError: Missing path, not a bag, empty directory, no gyro topics, no operating
            point from the bag or the flags, or nothing of the frequency topic intact.
    """
    t_start = time.perf_counter()
    with BagReader(path) as reader:
        counts = {name: info.message_count for name, info in reader.topics.items()}
        gyro = find_gyro_topics(reader.topics, topics, str(reader.path))
        freq_topic = gyro.frequencies
        if counts[freq_topic] == 0 and not reader.truncated:
            msg = f"{reader.path}: {freq_topic} has no messages"
            raise BagError(msg)
        resolved = resolve_config(reader, gyro, flags)
        config = resolved.config
        names = gyro.by_role()
        wanted = [v for v in (gyro.command, freq_topic, gyro.imu, gyro.rate_estimate) if v]
        raw = reader.read_messages(wanted)
        truncated = reader.truncated
        truncation = [str(t) for t in reader.truncations]
        recovered = reader.recovered_message_count
        damage = reader.damage
        notes = [reader.metadata_problem] if reader.metadata_problem else []
        notes += resolved.notes
    if not len(raw[freq_topic]):
        lost = damaged_summary(damage)
        msg = (
            f"{reader.path}: nothing of {freq_topic} is intact"
            + (f" ({len(damage)} damaged ranges)" if lost else "")
            + (f"; {truncation[0]}" if truncation else "")
        )
        raise BagError(msg)
    messages_read = sum(len(r) for r in raw.values())

    op = config.operating_point()
    axis = config.axis_index
    estimator = RateEstimator(op, config.noise)

    # Offline inversion: rate_estimator's filter and call, over every pair at once.
    fr = raw[freq_topic]
    freqs = decode_vector3_stamped(fr.payloads)
    lo, hi, z = freqs.xyz[:, 0], freqs.xyz[:, 1], freqs.xyz[:, 2]
    measurable = np.isfinite(lo) & np.isfinite(hi) & np.isin(z, (-1.0, 0.0, 1.0))
    whirl = np.where(measurable, z, 1.0).astype(np.int64)
    safe_lo = np.where(measurable, lo, 1.0)
    safe_hi = np.where(measurable, hi, 1.0)
    rate, ok = estimator.estimate(safe_lo, safe_hi, whirl)
    valid = np.asarray(ok & measurable)
    offline = Series(freqs.stamp_ns, np.where(valid, rate, np.nan), fr.log_time_ns)
    t0_ns = int(freqs.stamp_ns[0]) if freqs.stamp_ns.size else 0

    online: dict[str, Series] = {}
    for topic in ONLINE_TOPICS:
        online_name = names[topic]
        if online_name is None:
            continue
        batch = decode_imu(raw[online_name].payloads)
        online[topic] = Series(
            batch.stamp_ns, batch.angular_velocity_rad_s[:, axis], raw[online_name].log_time_ns
        )
    online_topic = next((t for t in ONLINE_TOPICS if t in online and online[t].stamp_ns.size), None)
    if online_topic is None:
        online_topic = next((t for t in ONLINE_TOPICS if t in online), None)

    # Commanded rate on the frequency stamps.
    cmd_name = gyro.command
    command, source = commanded_rate(
        config,
        offline.stamp_ns,
        offline.rate_rad_s,
        None if cmd_name is None else raw[cmd_name],
        profile_known=resolved.profile_known,
    )

    metrics = replay_metrics(config, offline, valid, online, online_topic, command, allan)
    if command is not None:
        metrics["command_clamped_samples"] = int(
            np.sum(np.abs(command[np.isfinite(command)]) > max_rate_rad_s(op))
        )
    result = ReplayResult(
        path=Path(path),
        config=config,
        topics=counts,
        truncated=truncated,
        truncation=truncation,
        recovered_message_count=recovered,
        t0_ns=t0_ns,
        offline=offline,
        valid=valid,
        online=online,
        online_topic=online_topic,
        command=command,
        command_source=source,
        metrics=metrics,
        messages_read=messages_read,
        operating_point_from=resolved.source,
        damage=damage,
        notes=tuple(notes),
    )
    result.elapsed_s = time.perf_counter() - t_start
    return result


__all__ = [
    "OperatingPointFlags",
    "ReplayResult",
    "damaged_summary",
    "Series",
    "allan_deviation",
    "error_stats",
    "fit_profile_t0",
    "plot_replay",
    "replay_bag",
    "tracking_lag_s",
]
